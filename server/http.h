/* http.h -- the libmicrohttpd glue: the daemon, body accumulation with a
 * hard cap, routing, CORS, API keys, request ids, the access log.
 * Prefix http_.  Handlers (routes_*.c) and sessions (stream.c) see an
 * http_req of server.h and answer through its rd_reply / rd_error; only
 * main.c starts and stops the daemon through this header. */
#ifndef RD_HTTP_H
#define RD_HTTP_H

#include <stddef.h>

#include "server.h"

/* Start listening; the actual port in *port.  -1 with a message on failure. */
int http_start(server *s, int *port, char *err, size_t errlen);
/* Stop accepting connections (the listening socket is closed). */
void http_quiesce(server *s);
/* Stop the daemon (closes every connection) and free what http_start made. */
void http_stop(server *s);

#endif
