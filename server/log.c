/* log.c -- stderr log lines, text ("reactd: info: ...") or JSON objects. */
#include "log.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "json_write.h"

static int log_format = LOG_TEXT;

void log_set_format(int format)
{
    log_format = format;
}

/* ISO 8601 UTC with milliseconds: the timestamp of both formats. */
static void now_iso(char *out, size_t cap)
{
    struct timespec ts;
    struct tm tm;
    clock_gettime(CLOCK_REALTIME, &ts);
    gmtime_r(&ts.tv_sec, &tm);
    size_t n = strftime(out, cap, "%Y-%m-%dT%H:%M:%S", &tm);
    snprintf(out + n, cap - n, ".%03ldZ", ts.tv_nsec / 1000000);
}

/* Write a line in one call so concurrent lines never mix. */
static void emit(const char *line, size_t len)
{
    fwrite(line, 1, len, stderr);
    fflush(stderr);
}

void log_msg(const char *level, const char *fmt, ...)
{
    char msg[1024], ts[40];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    /* keep it one line whatever the message held */
    for (char *p = msg; *p; p++)
        if (*p == '\n' || *p == '\r')
            *p = ' ';
    now_iso(ts, sizeof ts);
    if (log_format == LOG_JSON) {
        pj_buf b;
        size_t len;
        pj_buf_init(&b);
        pj_buf_puts(&b, "{\"ts\":");
        pj_buf_string(&b, ts);
        pj_buf_puts(&b, ",\"level\":");
        pj_buf_string(&b, level);
        pj_buf_puts(&b, ",\"msg\":");
        pj_buf_string(&b, msg);
        pj_buf_puts(&b, "}\n");
        char *line = pj_buf_finish(&b, &len);
        if (line) {
            emit(line, len);
            free(line);
        }
        return;
    }
    char line[1200];
    int n = snprintf(line, sizeof line, "%s reactd: %s: %s\n", ts, level, msg);
    if (n > 0)
        emit(line, (size_t)n < sizeof line ? (size_t)n : sizeof line - 1);
}

void log_access(const char *method, const char *path, int status, unsigned long long bytes,
                unsigned long long micros, const char *request_id)
{
    char ts[40];
    now_iso(ts, sizeof ts);
    pj_buf b;
    size_t len;
    pj_buf_init(&b);
    if (log_format == LOG_JSON) {
        pj_buf_puts(&b, "{\"ts\":");
        pj_buf_string(&b, ts);
        pj_buf_puts(&b, ",\"level\":\"info\",\"msg\":\"access\",\"method\":");
        pj_buf_string(&b, method);
        pj_buf_puts(&b, ",\"path\":");
        pj_buf_string(&b, path);
        pj_buf_puts(&b, ",\"status\":");
        pj_buf_int(&b, status);
        pj_buf_puts(&b, ",\"bytes\":");
        pj_buf_int(&b, (long long)bytes);
        pj_buf_puts(&b, ",\"us\":");
        pj_buf_int(&b, (long long)micros);
        pj_buf_puts(&b, ",\"request_id\":");
        pj_buf_string(&b, request_id);
        pj_buf_puts(&b, "}\n");
    } else {
        /* The path is client text: escape it as a JSON string so a request
         * cannot forge log lines; ids are sanitized by http.c already. */
        pj_buf_puts(&b, ts);
        pj_buf_puts(&b, " reactd: access: ");
        pj_buf_puts(&b, method);
        pj_buf_char(&b, ' ');
        pj_buf_string(&b, path);
        pj_buf_char(&b, ' ');
        pj_buf_int(&b, status);
        pj_buf_char(&b, ' ');
        pj_buf_int(&b, (long long)bytes);
        pj_buf_puts(&b, "B ");
        pj_buf_int(&b, (long long)micros);
        pj_buf_puts(&b, "us id=");
        pj_buf_puts(&b, request_id);
        pj_buf_char(&b, '\n');
    }
    char *line = pj_buf_finish(&b, &len);
    if (line) {
        emit(line, len);
        free(line);
    }
}
