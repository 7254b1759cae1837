/* spread.h -- connections spread over the HTTP workers (issue #15 step 6).
 * Prefix spread_.
 *
 * libmicrohttpd's own thread pool lets every worker accept from the one
 * listening socket, up to ten connections a wake-up, and a keep-alive
 * connection stays with the worker that accepted it: a burst of 16 lands
 * 10/6 or worse and the loaded worker's requests queue behind each other.
 * Here one acceptor thread owns the listening socket and hands each
 * connection (MHD_add_connection) to one of N single-thread daemons: the
 * one with the fewest connections, ties taken in turn.
 *
 * A worker's count goes up when the acceptor hands it a connection (so a
 * burst accepted before any worker has run is spread too) and down when
 * libmicrohttpd announces the close (MHD_CONNECTION_NOTIFY_CLOSED, through
 * spread_notify).  (libmicrohttpd 0.9.75 takes a connection handed to a
 * daemon with its own thread on that thread, and says nothing when it
 * fails there before NOTIFY_STARTED: out of memory for the connection's
 * pool, or over its own connection limit.  The second cannot happen, each
 * worker's limit being the total; the first leaves the worker counted one
 * too many, which only skews the choice.)  The acceptor keeps libmicrohttpd's connection limit for
 * all the workers together: at the limit it stops accepting and the
 * kernel's backlog holds the newcomers, as libmicrohttpd does itself,
 * until a connection closes. */
#ifndef RD_SPREAD_H
#define RD_SPREAD_H

#include <stddef.h>

#include <microhttpd.h>

typedef struct spread spread;
typedef struct spread_worker spread_worker;

/* n workers, at most limit connections open among them; chain (with
 * chain_cls) is called first by spread_notify, for each connection.  NULL
 * with a message on failure. */
spread *spread_new(int n, int limit, MHD_NotifyConnectionCallback chain, void *chain_cls,
                   char *err, size_t errlen);
/* The cls of worker i's MHD_OPTION_NOTIFY_CONNECTION (spread_notify). */
spread_worker *spread_slot(spread *sp, int i);
/* Worker i's daemon (started with MHD_USE_NO_LISTEN_SOCKET | MHD_USE_ITC
 * and an internal thread, spread_notify as its notify callback). */
void spread_set_daemon(spread *sp, int i, struct MHD_Daemon *d);
struct MHD_Daemon *spread_daemon(spread *sp, int i);
int spread_workers(const spread *sp);
/* Start the acceptor on a listening, non-blocking socket, which it owns
 * from then on (closed by spread_quiesce), even when this fails (-1). */
int spread_start(spread *sp, int listen_fd, char *err, size_t errlen);
/* Stop accepting: the acceptor ends and the listening socket is closed;
 * the workers go on with the connections they have.  Idempotent. */
void spread_quiesce(spread *sp);
/* After every daemon has stopped (spread_quiesce first, if need be). */
void spread_free(spread *sp);

/* MHD_OPTION_NOTIFY_CONNECTION's callback; cls is spread_slot(sp, i). */
void spread_notify(void *cls, struct MHD_Connection *conn, void **socket_context,
                   enum MHD_ConnectionNotificationCode code);

/* Connections handed to worker i and not closed yet (tests, metrics). */
int spread_load(spread *sp, int i);
/* Connections accepted and dropped: at the limit of descriptors, or
 * refused by libmicrohttpd (MHD_add_connection failed; it closed them). */
unsigned long long spread_dropped(spread *sp);

#endif
