/* http_client.c -- POST a /v1/react request file to reactd over a plain
 * POSIX socket (no HTTP library), print a summary, save the answer.
 *
 *     build/examples/http_client [-o reaction.json] URL REQUEST.json
 *     build/examples/http_client http://127.0.0.1:8080 clients/curl/request-hh8.json
 *
 * The request is checked with the project's own codec (proto/pose_json.h,
 * stage 1: JSON, "model", "return") before it is sent, and the answer is
 * read back with it.  REACTD_API_KEY, when set, is sent as
 * "Authorization: Bearer KEY".  Exit status: 0 on a 200, 1 on an error
 * answer (its JSON on stdout), 2 on a usage, file or connection error. */
#include <errno.h>
#include <netdb.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "pose_json.h"

static char *read_file(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL;
    size_t cap = 0, n = 0, got;
    if (!f)
        return NULL;
    do {
        if (n + 65536 > cap) {
            char *nb = realloc(buf, cap = n + 65536 + cap);
            if (!nb) {
                free(buf);
                fclose(f);
                return NULL;
            }
            buf = nb;
        }
        got = fread(buf + n, 1, cap - n - 1, f);
        n += got;
    } while (got > 0);
    fclose(f);
    buf[n] = '\0';
    *len = n;
    return buf;
}

/* http://HOST[:PORT][/PREFIX] -> host, port, prefix (without a trailing /).
 * HOST may be [IPv6]. */
static int parse_url(const char *url, char *host, size_t hcap, char *port, size_t pcap,
                     char *prefix, size_t xcap)
{
    if (strncmp(url, "http://", 7) != 0)
        return -1;
    const char *h = url + 7, *end = h + strcspn(h, "/"), *hs = h, *he, *colon;
    if (*h == '[') {
        hs = h + 1;
        he = memchr(hs, ']', (size_t)(end - hs));
        if (!he)
            return -1;
        colon = he + 1 < end && he[1] == ':' ? he + 1 : NULL;
    } else {
        colon = memchr(h, ':', (size_t)(end - h));
        he = colon ? colon : end;
    }
    size_t nl = (size_t)(he - hs);
    if (nl == 0 || nl >= hcap)
        return -1;
    memcpy(host, hs, nl);
    host[nl] = '\0';
    if (colon)
        snprintf(port, pcap, "%.*s", (int)(end - colon - 1), colon + 1);
    else
        snprintf(port, pcap, "80");
    snprintf(prefix, xcap, "%s", end);
    size_t pl = strlen(prefix);
    while (pl > 0 && prefix[pl - 1] == '/')
        prefix[--pl] = '\0';
    return port[0] ? 0 : -1;
}

static int connect_to(const char *host, const char *port)
{
    struct addrinfo hints = {0}, *ai, *p;
    hints.ai_socktype = SOCK_STREAM;
    int rc = getaddrinfo(host, port, &hints, &ai), fd = -1;
    if (rc != 0) {
        fprintf(stderr, "http_client: %s: %s\n", host, gai_strerror(rc));
        return -1;
    }
    for (p = ai; p && fd < 0; p = p->ai_next) {
        fd = socket(p->ai_family, p->ai_socktype, p->ai_protocol);
        if (fd >= 0 && connect(fd, p->ai_addr, p->ai_addrlen) < 0) {
            close(fd);
            fd = -1;
        }
    }
    freeaddrinfo(ai);
    if (fd < 0)
        fprintf(stderr, "http_client: connect %s:%s: %s\n", host, port, strerror(errno));
    return fd;
}

static int send_all(int fd, const char *p, size_t n)
{
    while (n > 0) {
        ssize_t w = send(fd, p, n, MSG_NOSIGNAL);
        if (w < 0 && errno == EINTR)
            continue;
        if (w <= 0)
            return -1;
        p += w;
        n -= (size_t)w;
    }
    return 0;
}

int main(int argc, char **argv)
{
    const char *out_path = NULL;
    int a = 1;
    if (argc > 2 && strcmp(argv[1], "-o") == 0) {
        out_path = argv[2];
        a = 3;
    }
    if (argc - a != 2) {
        fprintf(stderr, "usage: %s [-o reaction.json] URL REQUEST.json\n", argv[0]);
        return 2;
    }
    const char *url = argv[a], *req_path = argv[a + 1];
    char host[256], port[16], prefix[512];
    if (parse_url(url, host, sizeof host, port, sizeof port, prefix, sizeof prefix) < 0) {
        fprintf(stderr, "http_client: %s: expected http://HOST[:PORT]\n", url);
        return 2;
    }
    size_t body_len;
    char *body = read_file(req_path, &body_len);
    if (!body) {
        fprintf(stderr, "http_client: %s: %s\n", req_path, strerror(errno));
        return 2;
    }
    /* Stage 1 of the daemon's own parser: catch a broken file here. */
    pj_request rq;
    pj_error e;
    if (pj_parse_react_request(body, body_len, NULL, &rq, &e) < 0) {
        fprintf(stderr, "http_client: %s: %s\n", req_path, e.message);
        free(body);
        return 2;
    }
    pj_request_free(&rq);

    int fd = connect_to(host, port);
    if (fd < 0) {
        free(body);
        return 2;
    }
    const char *key = getenv("REACTD_API_KEY");
    char head[1024];
    int hl = snprintf(head, sizeof head,
                      "POST %s/v1/react HTTP/1.1\r\nHost: %s:%s\r\nUser-Agent: reactd-http_client\r\n"
                      "Content-Type: application/json\r\nAccept: application/json\r\n"
                      "Content-Length: %zu\r\nConnection: close\r\n%s%s%s\r\n",
                      prefix, host, port, body_len, key && *key ? "Authorization: Bearer " : "",
                      key && *key ? key : "", key && *key ? "\r\n" : "");
    if (hl < 0 || (size_t)hl >= sizeof head || send_all(fd, head, (size_t)hl) < 0 ||
        send_all(fd, body, body_len) < 0) {
        fprintf(stderr, "http_client: sending: %s\n", strerror(errno));
        close(fd);
        free(body);
        return 2;
    }
    free(body);

    /* Read the whole answer (Connection: close: the server closes after it). */
    pj_buf in;
    pj_buf_init(&in);
    for (;;) {
        char *p = pj_buf_reserve(&in, 65536);
        if (!p)
            break;
        ssize_t r = recv(fd, p, 65536, 0);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0)
            break;
        in.len += (size_t)r;
    }
    close(fd);
    size_t n;
    char *resp = pj_buf_finish(&in, &n);
    char *sep = resp ? strstr(resp, "\r\n\r\n") : NULL;
    int status = 0;
    if (!sep || sscanf(resp, "HTTP/1.%*d %d", &status) != 1) {
        fprintf(stderr, "http_client: %s: no HTTP answer\n", url);
        free(resp);
        return 2;
    }
    const char *json = sep + 4;
    size_t json_len = n - (size_t)(json - resp);

    if (status != 200) {
        printf("%.*s\n", (int)json_len, json);
        fprintf(stderr, "http_client: HTTP %d\n", status);
        free(resp);
        return 1;
    }
    if (out_path) {
        FILE *f = fopen(out_path, "wb");
        if (!f || fwrite(json, 1, json_len, f) != json_len || fclose(f) != 0) {
            fprintf(stderr, "http_client: %s: %s\n", out_path, strerror(errno));
            free(resp);
            return 2;
        }
    }
    /* A summary, read back with the same codec. */
    cJSON *root;
    if (pj_parse_json(json, json_len, NULL, &root, &e) < 0) {
        fprintf(stderr, "http_client: answer: %s\n", e.message);
        free(resp);
        return 2;
    }
    const cJSON *model = cJSON_GetObjectItemCaseSensitive(root, "model");
    const cJSON *frames = cJSON_GetObjectItemCaseSensitive(root, "frames");
    const cJSON *joints = cJSON_GetObjectItemCaseSensitive(root, "joints");
    const cJSON *classes = cJSON_GetObjectItemCaseSensitive(root, "classes");
    const cJSON *pred = cJSON_GetObjectItemCaseSensitive(classes, "predicted");
    const cJSON *realism = cJSON_GetObjectItemCaseSensitive(root, "realism");
    const cJSON *reaction = cJSON_GetObjectItemCaseSensitive(root, "reaction");
    int J = cJSON_IsNumber(joints) ? joints->valueint : 0;
    rg_real root0[RG_MAX_JOINTS * 3];
    int have_pose = J > 0 && J <= RG_MAX_JOINTS && cJSON_IsArray(reaction) &&
                    pj_parse_pose(cJSON_GetArrayItem(reaction, 0), J, "reaction[0]", root0, &e) == 0;
    printf("HTTP 200: model %s, %d frames x %d joints", cJSON_IsString(model) ? model->valuestring : "?",
           cJSON_IsNumber(frames) ? frames->valueint : 0, J);
    if (have_pose)
        printf(", reactor root at t=0 (%.3f, %.3f, %.3f)", root0[0], root0[1], root0[2]);
    if (cJSON_IsString(pred))
        printf(", predicted %s", pred->valuestring);
    if (cJSON_IsNumber(realism))
        printf(", realism %.3f", realism->valuedouble);
    printf("%s%s\n", out_path ? " -> " : "", out_path ? out_path : "");
    cJSON_Delete(root);
    free(resp);
    return 0;
}
