/* guard.h -- what keeps slow and greedy clients from locking others out
 * (issue #12): a deadline for a request's headers and one for its body,
 * --max-connections with a reserve the health probes can always use, and
 * the budget of request and response bytes held in memory at once.
 * Prefix guard_.
 *
 * Every libmicrohttpd connection is tracked from accept to close
 * (MHD_OPTION_NOTIFY_CONNECTION) with the phase it is in, which http.c
 * moves on: waiting for headers, receiving the body, being answered, idle
 * between keep-alive requests, or upgraded (the WebSocket session owns it
 * then; never touched again).  A thread looks at them every 100 ms:
 *
 *   - headers not in after --header-timeout seconds (from the accept, or
 *     from the request line on a keep-alive connection), or a body not in
 *     after --body-timeout seconds from its headers: answered 408 in the
 *     error JSON and closed;
 *   - more than --max-connections open: the connections that have waited
 *     on their client the longest (headers, body or keep-alive; at least a
 *     second) are closed to make room (a new connection does the same at
 *     once).  libmicrohttpd's own limit is --max-connections + RESERVE, so
 *     a probe is accepted while the slow ones are pushed out; a connection
 *     accepted beyond --max-connections with nobody to push out is a
 *     reserve one: only /healthz and /v2/health/{live,ready} are served on
 *     it (everything else 503), and it closes after its answer.
 *
 * Closing a connection the guard does not own: it writes the canned answer
 * (a request mid-headers or mid-body has nothing else in flight on the
 * socket) and shuts the socket down, which libmicrohttpd sees as the peer
 * closing; it closes the descriptor itself.  The descriptor is valid
 * throughout: libmicrohttpd announces a close (NOTIFY_CLOSED, which takes
 * the guard's lock) before it closes the socket. */
#ifndef RD_GUARD_H
#define RD_GUARD_H

#include <stddef.h>

#include <microhttpd.h>

#include "config.h"

/* Connections beyond --max-connections libmicrohttpd still accepts. */
#define GUARD_RESERVE 16

enum { GP_HEADERS, GP_BODY, GP_BUSY, GP_IDLE, GP_UPGRADED };

typedef struct guard guard;
typedef struct guard_conn guard_conn;

/* Start the watch thread; NULL with a message on failure. */
guard *guard_new(const cfg *c, char *err, size_t errlen);
/* Stop the thread and free; after MHD_stop_daemon (every connection gone). */
void guard_free(guard *g);

/* MHD_OPTION_NOTIFY_CONNECTION's callback; cls is the guard. */
void guard_notify(void *cls, struct MHD_Connection *conn, void **socket_context,
                  enum MHD_ConnectionNotificationCode code);
/* The tracked state of a connection (NULL when it has none: out of memory). */
guard_conn *guard_of(struct MHD_Connection *conn);
/* The request line arrived (a keep-alive connection starts a new request). */
void guard_request_line(guard *g, guard_conn *gc);
void guard_phase(guard *g, guard_conn *gc, int phase);
/* Admitted beyond --max-connections: health probes only. */
int guard_is_reserve(const guard_conn *gc);
/* The status of an answer written outside libmicrohttpd (for the log);
 * only ever used by the connection's own libmicrohttpd thread. */
void guard_note_status(guard_conn *gc, int status);
int guard_noted_status(const guard_conn *gc);
/* Connections open now. */
int guard_open(guard *g);

/* The in-flight bytes budget (--max-inflight-bytes): take n bytes (1), or
 * 0 when that would go over it; give them back when freed. */
int guard_bytes_take(guard *g, size_t n);
void guard_bytes_give(guard *g, size_t n);
size_t guard_bytes(guard *g);

#endif
