# reactd_client.gd -- a client of reactd's HTTP API for Godot 3 (HTTPRequest):
# POST /v1/react, GET /v1/models, /v1/examples, /healthz.  The streaming
# session is reactd_stream.gd.
#
#     const ReactdClient = preload("res://addons/reactd/reactd_client.gd")
#     var client = ReactdClient.new("http://127.0.0.1:8080")
#     add_child(client)                        # HTTPRequest nodes live in the tree
#     var ex = yield(client.example("hh8", "waving", "hh8-online", 40), "completed")
#     var r = yield(client.react(ex.actor, ex.model, ex.reactor_start, ["classes"]), "completed")
#     if r.has("error"): push_error(r.error.message)
#     else: print(r.classes.predicted, " ", r.reaction.size())
#
# Every call is a coroutine (yield on "completed") that returns the decoded
# JSON answer, or on failure a Dictionary in reactd's error shape,
# {"error": {"code", "type", "message"}} (code 0: no connection).  Poses are
# Arrays of J [x, y, z] in metres, y up, right-handed (Godot's own frame), in
# the model's joint order.  Numbers go out with 9 decimals: Godot 3's
# JSON.print keeps only 6.
extends Node

const VERSION = "0.1.0"

var url = "http://127.0.0.1:8080"
var api_key = ""


func _init(base_url = "http://127.0.0.1:8080", key = ""):
	url = base_url.rstrip("/")
	api_key = key


func headers(json_body = false):
	var h = PoolStringArray(["Accept: application/json", "User-Agent: reactd-client-godot/" + VERSION])
	if json_body:
		h.append("Content-Type: application/json")
	if api_key != "":
		h.append("Authorization: Bearer " + api_key)
	return h


static func error_dict(code, type, message):
	return {"error": {"code": code, "type": type, "message": message}}


# Any route: the decoded answer, or an error Dictionary.
func request(method, path, body_text = ""):
	var http = HTTPRequest.new()
	http.download_chunk_size = 65536
	add_child(http)
	var m = HTTPClient.METHOD_POST if method == "POST" else HTTPClient.METHOD_GET
	var err = http.request(url + path, headers(body_text != ""), false, m, body_text)
	if err != OK:
		http.queue_free()
		yield(get_tree(), "idle_frame")  # a coroutine yields on every path
		return error_dict(0, "client_error", "HTTPRequest.request: error %d" % err)
	var res = yield(http, "request_completed")
	http.queue_free()
	var result = res[0]
	var status = res[1]
	var text = res[3].get_string_from_utf8()
	if result != HTTPRequest.RESULT_SUCCESS:
		return error_dict(0, "connection_error", "%s%s: HTTPRequest result %d" % [url, path, result])
	var parsed = JSON.parse(text)
	if parsed.error != OK:
		return error_dict(status, "http_error", text.substr(0, 200).strip_edges())
	var j = parsed.result
	if status < 200 or status >= 300:
		if typeof(j) == TYPE_DICTIONARY and j.has("error") and typeof(j.error) == TYPE_DICTIONARY:
			return j
		return error_dict(status, "http_error", text.substr(0, 200).strip_edges())
	return j


func health():
	var r = yield(request("GET", "/healthz"), "completed")
	if r.has("error") and r.error.code == 503:
		return {"status": "draining"}
	return r


func models():
	return yield(request("GET", "/v1/models"), "completed")


func model(name):
	return yield(request("GET", "/v1/models/" + name.percent_encode()), "completed")


func examples():
	return yield(request("GET", "/v1/examples"), "completed")


func example(skeleton, cls, for_model = "", frames = 0):
	var q = []
	if for_model != "":
		q.append("model=" + for_model.percent_encode())
	if frames > 0:
		q.append("frames=%d" % frames)
	var path = "/v1/examples/%s/%s" % [skeleton.percent_encode(), cls.percent_encode()]
	if q.size() > 0:
		path += "?" + PoolStringArray(q).join("&")
	return yield(request("GET", path), "completed")


# POST /v1/react: want is an Array of "classes", "attention"; reactor_start
# (B's first pose) for seeded models, else null.
func react(actor, for_model = "", reactor_start = null, want = []):
	var parts = ['"actor":' + motion_json(actor)]
	if for_model != "":
		parts.append('"model":' + JSON.print(for_model))
	if want.size() > 0:
		parts.append('"return":' + JSON.print(want))
	if reactor_start != null:
		parts.append('"reactor_start":' + pose_json(reactor_start))
	return yield(request("POST", "/v1/react", "{" + PoolStringArray(parts).join(",") + "}"), "completed")


# ---- JSON for poses, with 9 decimals ----------------------------------------------

static func number_json(x):
	var s = "%.9f" % float(x)
	if "." in s:
		s = s.rstrip("0").rstrip(".")
	if s == "-0":
		s = "0"
	return s


static func pose_json(pose):
	var joints = PoolStringArray()
	for j in pose:
		var p = j
		if typeof(j) == TYPE_VECTOR3:
			p = [j.x, j.y, j.z]
		joints.append("[%s,%s,%s]" % [number_json(p[0]), number_json(p[1]), number_json(p[2])])
	return "[" + joints.join(",") + "]"


static func motion_json(frames):
	var out = PoolStringArray()
	for pose in frames:
		out.append(pose_json(pose))
	return "[" + out.join(",") + "]"
