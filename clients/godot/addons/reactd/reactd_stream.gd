# reactd_stream.gd -- one streaming session on reactd's /v1/stream WebSocket
# (proto/streaming.md) for Godot 3 (WebSocketClient): the actor's poses go
# one at a time, each answered by the reactor's pose for the same frame.
#
#     const ReactdStream = preload("res://addons/reactd/reactd_stream.gd")
#     var s = ReactdStream.new()
#     add_child(s)                             # it polls its socket in _process
#     var ready = yield(s.open("http://127.0.0.1:8080", "hh8-online", reactor_start), "completed")
#     if ready.type != "ready": push_error(ready.error.message)
#     var r = yield(s.step(pose), "completed") # {"type": "reaction", "t", "pose", ...}
#     var summary = yield(s.end(), "completed")
#
# Every message sent (start, a frame, end) gets one answer, in order; each
# call returns it (await one before the next): "ready", "reaction",
# "summary", an "error" ({"type": "error", "error": {"code", "type",
# "message"}}; the session goes on after a refused frame), or
# {"type": "closed", "code", "reason"} once the connection is gone.  Every
# text message also comes as the signal message_received(msg).  With
# f32 = true, poses travel as float32 binary and step() answers
# {"type": "reaction", "pose": [...]} without t.  The API key goes as
# ?api_key= (the daemon accepts it on this route).
extends Node

const ReactdClient = preload("res://addons/reactd/reactd_client.gd")

signal message_received(msg)
signal _answer(msg)

var ws = WebSocketClient.new()
var ready = null
var f32 = false
var closed = null      # {"type": "closed", "code", "reason"} once closed
var _base = ""
var _key = ""
var _close_code = 1006
var _close_reason = ""
var _opened = false


func _ready():
	ws.connect("connection_established", self, "_on_established")
	ws.connect("connection_error", self, "_on_error")
	ws.connect("connection_closed", self, "_on_closed")
	ws.connect("server_close_request", self, "_on_close_request")
	ws.connect("data_received", self, "_on_data")


func _process(_delta):
	if ws.get_connection_status() != WebSocketClient.CONNECTION_DISCONNECTED:
		ws.poll()


# Connect and send start; the ready message, or an error / closed Dictionary.
# want_attention: every reaction carries its attention row (json only).
func open(base_url, model = "", reactor_start = null, want_attention = false, binary = false, api_key = ""):
	_base = base_url.rstrip("/")
	_key = api_key
	var u = _base.replace("http://", "ws://").replace("https://", "wss://") + "/v1/stream"
	if api_key != "":
		u += "?api_key=" + api_key.percent_encode()
	var err = ws.connect_to_url(u)
	if err != OK:
		yield(get_tree(), "idle_frame")  # a coroutine yields on every path
		return _closed_now(1006, "connect_to_url: error %d" % err)
	var m = yield(self, "_answer")
	if m.type != "open":
		return m
	var parts = ['"type":"start"']
	if model != "":
		parts.append('"model":' + JSON.print(model))
	if want_attention:
		parts.append('"return":["attention"]')
	if reactor_start != null:
		parts.append('"reactor_start":' + ReactdClient.pose_json(reactor_start))
	if binary:
		parts.append('"encoding":"f32"')
	_send_text("{" + PoolStringArray(parts).join(",") + "}")
	m = yield(self, "_answer")
	if m.type == "ready":
		ready = m
		f32 = m.encoding == "f32"
	return m


func step(pose):
	if closed != null:
		yield(get_tree(), "idle_frame")
		return closed
	if f32:
		var b = StreamPeerBuffer.new()
		b.big_endian = false
		for j in pose:
			var p = [j.x, j.y, j.z] if typeof(j) == TYPE_VECTOR3 else j
			for c in 3:
				b.put_float(p[c])
		ws.get_peer(1).set_write_mode(WebSocketPeer.WRITE_MODE_BINARY)
		ws.get_peer(1).put_packet(b.data_array)
	else:
		_send_text('{"type":"frame","pose":' + ReactdClient.pose_json(pose) + "}")
	return yield(self, "_answer")


# The summary; the daemon then closes the connection (1000).
func end():
	if closed != null:
		yield(get_tree(), "idle_frame")
		return closed
	_send_text('{"type":"end"}')
	return yield(self, "_answer")


func close(code = 1000):
	if ws.get_connection_status() != WebSocketClient.CONNECTION_DISCONNECTED:
		ws.disconnect_from_host(code)


func _send_text(text):
	ws.get_peer(1).set_write_mode(WebSocketPeer.WRITE_MODE_TEXT)
	ws.get_peer(1).put_packet(text.to_utf8())


func _closed_now(code, reason):
	closed = {"type": "closed", "code": code, "reason": reason}
	return closed


func _on_established(_protocol):
	_opened = true
	emit_signal("_answer", {"type": "open"})


func _on_error():
	if _opened:
		_on_closed(false)
		return
	# the handshake's refusal says nothing of why here: a plain GET of the
	# route gets the daemon's JSON error (401, 403, 404; a bare GET is 400)
	var probe = ReactdClient.new(_base, _key)
	add_child(probe)
	var r = yield(probe.request("GET", "/v1/stream"), "completed")
	probe.queue_free()
	_closed_now(1006, "the WebSocket connection failed")
	if r.has("error") and r.error.code != 400 and r.error.code != 0:
		emit_signal("_answer", {"type": "error", "error": r.error})
	else:
		emit_signal("_answer", closed)


func _on_close_request(code, reason):
	_close_code = code
	_close_reason = reason


func _on_closed(_clean):
	if closed == null:
		_closed_now(_close_code, _close_reason)
	emit_signal("_answer", closed)


func _on_data():
	var peer = ws.get_peer(1)
	while peer.get_available_packet_count() > 0:
		var data = peer.get_packet()
		var m
		if peer.was_string_packet():
			var p = JSON.parse(data.get_string_from_utf8())
			m = p.result if p.error == OK and typeof(p.result) == TYPE_DICTIONARY else {
				"type": "error", "error": {"code": 0, "type": "protocol_error", "message": "not JSON"}}
			emit_signal("message_received", m)
		else:
			var b = StreamPeerBuffer.new()
			b.big_endian = false
			b.data_array = data
			var pose = []
			for _j in data.size() / 12:
				pose.append([b.get_float(), b.get_float(), b.get_float()])
			m = {"type": "reaction", "pose": pose}
		emit_signal("_answer", m)
