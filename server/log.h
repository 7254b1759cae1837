/* log.h -- the daemon's stderr log: one line per event, text or JSON.
 * Prefix log_.  Every function is thread-safe (one fputs per line, so lines
 * from different threads never interleave). */
#ifndef RD_LOG_H
#define RD_LOG_H

enum { LOG_TEXT = 0, LOG_JSON = 1 };

void log_set_format(int format);
/* level: "info", "warn", "error".  A one-line message. */
void log_msg(const char *level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* The access-log line of one request. */
void log_access(const char *method, const char *path, int status, unsigned long long bytes,
                unsigned long long micros, const char *request_id);

#endif
