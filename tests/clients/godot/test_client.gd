# test_client.gd -- the Godot client (clients/godot) against a live reactd,
# headless: tests/clients/test_godot_client.py copies clients/godot into a
# scratch project, adds this file and runs
#
#     godot3-server --path PROJECT -s res://test_client.gd
#
# with REACTD_URL, REACTD_KEYED_URL, REACTD_KEY and OUT_DIR in the
# environment.  Prints "ok - NAME" / "not ok - NAME: why" and a last line
# "N passed, M failed"; exits 1 on a failure.  OUT_DIR/react.json is what it
# read and sent, for the driver to compare with its own requests.
extends SceneTree

const ReactdClient = preload("res://addons/reactd/reactd_client.gd")
const ReactdStream = preload("res://addons/reactd/reactd_stream.gd")

var passed = 0
var failed = 0
var url = OS.get_environment("REACTD_URL")
var keyed_url = OS.get_environment("REACTD_KEYED_URL")
var key = OS.get_environment("REACTD_KEY")
var out_dir = OS.get_environment("OUT_DIR")
var why = ""


func _initialize():
	call_deferred("run_all")


func check(cond, what):
	if not cond and why == "":
		why = what
	return cond


func report(name):
	if why == "":
		passed += 1
		print("ok - " + name)
	else:
		failed += 1
		print("not ok - " + name + ": " + why)
	why = ""


func maxdiff(a, b):
	var m = 0.0
	for t in a.size():
		for j in a[t].size():
			for c in 3:
				m = max(m, abs(float(a[t][j][c]) - float(b[t][j][c])))
	return m


func new_client(u, k = ""):
	var c = ReactdClient.new(u, k)
	root.add_child(c)
	return c


func new_stream():
	var s = ReactdStream.new()
	root.add_child(s)
	return s


func run_all():
	var c = new_client(url)

	# ---- HTTP
	var h = yield(c.health(), "completed")
	check(h.has("status") and h.status == "ok", "health %s" % [h])
	var ms = yield(c.models(), "completed")
	check(ms.default == "hh8" and ms.models.size() == 3, "models %s" % [ms])
	var one = yield(c.model("hh8-online"), "completed")
	check(one.start == "seeded" and int(one.joints) == 8, "hh8-online %s" % [one])
	var nope = yield(c.model("nope"), "completed")
	check(nope.has("error") and int(nope.error.code) == 404 and nope.error.type == "not_found", "404 %s" % [nope])
	check(nope.error.message == 'model: unknown model "nope"', nope.error.message)
	var down = yield(new_client("http://127.0.0.1:9").health(), "completed")
	check(down.has("error") and int(down.error.code) == 0, "no server %s" % [down])
	report("health, models, error answers")

	var ex = yield(c.example("hh8", "waving", "hh8-online", 20), "completed")
	var off = yield(c.react(ex.actor, "hh8-online", ex.reactor_start, ["classes", "attention"]), "completed")
	check(not off.has("error"), "react %s" % [off])
	if not off.has("error"):
		check(int(off.frames) == 20 and off.reaction.size() == 20 and off.attention.size() == 20, "shape")
		var total = 0.0
		for p in off.classes.probabilities:
			total += p
		check(abs(total - 1.0) < 1e-4, "probabilities sum to %f" % total)
		var f = File.new()
		f.open(out_dir.plus_file("react.json"), File.WRITE)
		f.store_string('{"actor":%s,"reactor_start":%s,"reaction":%s}' % [ReactdClient.motion_json(ex.actor),
			ReactdClient.pose_json(ex.reactor_start), ReactdClient.motion_json(off.reaction)])
		f.close()
	var refused = yield(c.react(ex.actor, "hh8-online"), "completed")
	check(refused.has("error") and int(refused.error.code) == 400, "seeded without start %s" % [refused])
	check(refused.error.message.begins_with("reactor_start: required by this model"), refused.error.message)
	report("offline reaction with classes and attention")

	check(ReactdClient.number_json(0.123456789123) == "0.123456789", ReactdClient.number_json(0.123456789123))
	check(ReactdClient.number_json(-0.000123456789) == "-0.000123457", ReactdClient.number_json(-0.000123456789))
	check(ReactdClient.number_json(2.0) == "2" and ReactdClient.number_json(-0.0) == "0", "integers")
	check(ReactdClient.pose_json([Vector3(1, 2.5, -3)]) == "[[1,2.5,-3]]", ReactdClient.pose_json([Vector3(1, 2.5, -3)]))
	report("pose JSON keeps 9 decimals (JSON.print keeps 6)")

	# ---- the stream
	var s = new_stream()
	var ready = yield(s.open(url, "hh8-online", ex.reactor_start, true), "completed")
	check(ready.type == "ready" and int(ready.joints) == 8 and int(ready.fps) == 30, "ready %s" % [ready])
	var poses = []
	for t in ex.actor.size():
		var r = yield(s.step(ex.actor[t]), "completed")
		if not check(r.type == "reaction" and int(r.t) == t and r.attention.size() == t + 1, "frame %d: %s" % [t, r]):
			break
		poses.append(r.pose)
	check(poses.size() == 20 and maxdiff(poses, off.reaction) < 1e-4, "stream vs offline %f" % maxdiff(poses, off.reaction))
	var summary = yield(s.end(), "completed")
	check(summary.type == "summary" and int(summary.frames) == 20 and summary.classes.has("predicted"), "summary %s" % [summary])
	yield(create_timer(0.3), "timeout")
	check(s.closed != null and int(s.closed.code) == 1000, "closed %s" % [s.closed])
	var after = yield(s.step(ex.actor[0]), "completed")
	check(after.type == "closed", "a step after the end: %s" % [after])
	report("stream: JSON frames with attention are the offline causal reaction")

	s = new_stream()
	ready = yield(s.open(url, "hh8-online", ex.reactor_start, false, true), "completed")
	check(ready.type == "ready" and ready.encoding == "f32" and s.f32, "ready %s" % [ready])
	poses = []
	for t in 5:
		var r = yield(s.step(ex.actor[t]), "completed")
		poses.append(r.pose)
	check(poses[0].size() == 8 and maxdiff(poses, off.reaction.slice(0, 4)) < 1e-4, "f32 vs offline")
	summary = yield(s.end(), "completed")
	check(summary.type == "summary" and int(summary.frames) == 5, "summary %s" % [summary])
	report("stream: f32 binary frames")

	s = new_stream()
	var e = yield(s.open(url, "hh8-online"), "completed")
	check(e.type == "error" and int(e.error.code) == 400 and e.error.message == "reactor_start: required by this model", "%s" % [e])
	s.close()
	s = new_stream()
	e = yield(s.open(url, "nope"), "completed")
	check(e.type == "error" and int(e.error.code) == 404, "%s" % [e])
	s.close()
	s = new_stream()
	ready = yield(s.open(url, "hh8"), "completed")
	e = yield(s.step([[0, 1.1, 0]]), "completed")
	check(e.type == "error" and e.error.message == "pose: expected 8 joints, got 1", "%s" % [e])
	var ok = yield(s.step(ex.actor[0]), "completed")
	check(ok.type == "reaction" and int(ok.t) == 0, "after the error %s" % [ok])
	s.close()
	report("stream: refused start, a bad frame leaves the session as it was")

	var k = yield(new_client(keyed_url).models(), "completed")
	check(k.has("error") and int(k.error.code) == 401, "no key %s" % [k])
	k = yield(new_client(keyed_url, key).models(), "completed")
	check(k.has("models"), "with the key %s" % [k])
	s = new_stream()
	e = yield(s.open(keyed_url, "hh8"), "completed")
	check(e.type == "error" and int(e.error.code) == 401, "stream without the key %s" % [e])
	s = new_stream()
	ready = yield(s.open(keyed_url, "hh8", null, false, false, key), "completed")
	check(ready.type == "ready", "stream with the key %s" % [ready])
	if ready.type == "ready":
		yield(s.step(ex.actor[0]), "completed")
		summary = yield(s.end(), "completed")
		check(summary.type == "summary" and int(summary.frames) == 1, "%s" % [summary])
	report("API key: HTTP header, ?api_key= on the stream, the refusal's reason")

	# ---- the scene snippet, as a game would run it
	var demo = load("res://example/ReactdDemo.tscn").instance()
	demo.url = url
	root.add_child(demo)
	var fin = yield(demo, "finished")
	check(fin.type == "summary" and int(fin.frames) == 40 and demo.frames_done == 40, "demo %s" % [fin])
	check(demo.reactor_markers.size() == 8, "reactor markers")
	if demo.last_reaction != null:
		var p = demo.reactor_markers[1].global_transform.origin
		var q = demo.last_reaction.pose[1]
		check(p.distance_to(Vector3(q[0], q[1], q[2])) < 1e-5, "the reactor's head is not where the answer put it")
	report("example/ReactdDemo.tscn streams its actor's joints and moves the reactor")

	print("%d passed, %d failed" % [passed, failed])
	quit(0 if failed == 0 else 1)
