/* stream.h -- GET /v1/stream: WebSocket sessions of online reactions
 * (proto/streaming.md).  Prefix stream_.
 *
 * http.c runs the opening handshake through stream_check_upgrade (origin,
 * RFC 6455 checks, drain, the --max-sessions slot) and, on the access
 * handler's next call, answers 101.  Once
 * libmicrohttpd hands over the socket, stream_start runs the session on a
 * thread of its own: the session owns the socket, an rg_stream (only state,
 * never a model copy) and a reference to the model version it started
 * with, so a SIGHUP reload never changes the model under it.
 *
 * One thread per session (bounded by --max-sessions): a frame costs a
 * model step of some microseconds to a millisecond of CPU, so sessions
 * spread over the cores on their own and one slow client or model step
 * never delays another session; a thread parked in poll() costs no CPU.
 * The MHD worker threads only ever run the handshake.
 *
 * The messages themselves (start, frame, end; ready, reaction, summary,
 * error; binary f32 poses) are proto/stream_msg.h's: this module is the
 * session table, the threads and the socket I/O, and what a message means
 * for a session. */
#ifndef RD_STREAM_H
#define RD_STREAM_H

#include <stddef.h>

#include <microhttpd.h>

#include "server.h"
#include "ws.h"

/* Largest WebSocket frame and message (after reassembly) a session takes. */
#define STREAM_MAX_MESSAGE (64 * 1024)

/* Before http_start: the session table.  -1 with a message on failure. */
int stream_init(server *s, char *err, size_t errlen);

/* The handshake checks of a GET /v1/stream whose route, method and API key
 * http.c has passed.  0: accepted, a session slot is reserved (give it back
 * with stream_release_slot unless stream_start takes it over) and accept[]
 * holds Sec-WebSocket-Accept.  1: refused, the answer is in rq, and when
 * *hname is set the answer must carry that header (426: the version). */
int stream_check_upgrade(server *s, struct MHD_Connection *conn, http_req *rq,
                         const char *http_version, char accept[WS_ACCEPT_SIZE],
                         const char **hname, const char **hvalue);
void stream_release_slot(server *s);

/* After the 101: run a session on sock (extra_in: bytes MHD read past the
 * request).  Takes over the slot; closes through urh when done, or at once
 * when no session can be made. */
void stream_start(server *s, const char *request_id, const char *extra_in, size_t extra_len,
                  MHD_socket sock, struct MHD_UpgradeResponseHandle *urh);

/* SIGTERM: every session gets error 503 and close 1001; new handshakes 503. */
void stream_drain(server *s);
/* Drain, wait for every session thread to end, and refuse new sessions
 * from then on (stream_start closes their socket at once).  Before
 * http_stop. */
void stream_close(server *s);
/* Free the table (stream_close first if it has not run).  After http_stop:
 * until libmicrohttpd has let go of every connection, one may still give
 * back its handshake's slot (stream_release_slot). */
void stream_free(server *s);
/* Sessions running now. */
int stream_count(server *s);

/* The route's handler: only reached by a request that is not a WebSocket
 * upgrade attempt the access handler took over (never, in practice). */
void stream_http(http_req *rq);

#endif
