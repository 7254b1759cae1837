# demo.gd -- the scene snippet of reactd's Godot client (ReactdDemo.tscn):
# the actor's joints are Spatial markers (in a game, the player's skeleton:
# Skeleton.get_bone_global_pose, or IK targets); every tick at the model's
# fps their positions are streamed to reactd and the reactor's markers are
# moved to the answer.  Here the actor's markers play an example motion of
# /v1/examples, so the scene runs by itself.
extends Spatial

const ReactdClient = preload("res://addons/reactd/reactd_client.gd")
const ReactdStream = preload("res://addons/reactd/reactd_stream.gd")

signal finished(summary)

export var url = "http://127.0.0.1:8080"
export var model = "hh8-online"
export var api_key = ""

var client
var stream
var actor_markers = []
var reactor_markers = []
var frames_done = 0
var last_reaction = null


func _ready():
	# from the command line: godot3-server --path clients/godot --reactd-url=URL --quit-when-done
	for a in OS.get_cmdline_args():
		if a.begins_with("--reactd-url="):
			url = a.split("=", true, 1)[1]
		elif a == "--quit-when-done":
			connect("finished", self, "_quit")
	client = ReactdClient.new(url, api_key)
	add_child(client)
	stream = ReactdStream.new()
	add_child(stream)
	run()


func markers(n, colour):
	var out = []
	var mat = SpatialMaterial.new()
	mat.albedo_color = colour
	var headless = OS.get_name() == "Server"  # godot3-server draws nothing
	for _j in n:
		var m = Spatial.new()
		if not headless:
			m = MeshInstance.new()
			m.mesh = SphereMesh.new()
			m.scale = Vector3(0.04, 0.04, 0.04)
			m.material_override = mat
		add_child(m)
		out.append(m)
	return out


func joints(nodes):
	var pose = []
	for n in nodes:
		pose.append(n.global_transform.origin)
	return pose


func place(nodes, pose):
	for j in nodes.size():
		nodes[j].global_transform.origin = Vector3(pose[j][0], pose[j][1], pose[j][2])


func run():
	var info = yield(client.model(model), "completed")
	if info.has("error"):
		push_error("reactd: " + info.error.message)
		emit_signal("finished", info)
		return
	var ex = yield(client.example(info.skeleton.name, info.labels[0], model, 40), "completed")
	if ex.has("error"):
		push_error("reactd: " + ex.error.message)
		emit_signal("finished", ex)
		return
	actor_markers = markers(int(info.joints), Color(0.12, 0.47, 0.71))
	reactor_markers = markers(int(info.joints), Color(0.84, 0.15, 0.16))
	place(actor_markers, ex.actor[0])
	var start = null
	if info.start == "seeded":
		place(reactor_markers, ex.reactor_start)  # the reactor where it stands
		start = joints(reactor_markers)
	var ready = yield(stream.open(url, model, start, false, false, api_key), "completed")
	if ready.type != "ready":
		push_error("reactd: %s" % [ready])
		emit_signal("finished", ready)
		return
	for t in ex.actor.size():
		place(actor_markers, ex.actor[t])      # a game reads the player here
		var r = yield(stream.step(joints(actor_markers)), "completed")
		if r.type != "reaction":
			push_error("reactd: %s" % [r])
			break
		place(reactor_markers, r.pose)
		last_reaction = r
		frames_done += 1
		yield(get_tree().create_timer(1.0 / ready.fps), "timeout")
	var summary = yield(stream.end(), "completed")
	print("reactd: %d frames streamed, predicted %s" % [frames_done, summary.classes.predicted if summary.type == "summary" else "?"])
	emit_signal("finished", summary)


func _quit(summary):
	get_tree().quit(0 if summary.get("type") == "summary" else 1)
