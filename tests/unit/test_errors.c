/* test_errors.c -- reactd's one error table (server/errors.c, compiled in
 * here: the daemon's sources are not part of libreact): every status the
 * library or a codec can return reaches the client as the status and type
 * docs/api.md gives it, every kind has one row, and the error JSON is
 * made from the row. */
#include "errors.c"
#include "test.h"

#include <cjson/cJSON.h>

static void test_library_statuses(void)
{
    static const struct {
        int status_code, http;
        const char *type;
    } want[] = {
        {RG_EINVAL, 400, "invalid_request"}, {RG_ERANGE, 413, "too_large"},
        {RG_ENOTFOUND, 404, "not_found"},    {RG_ENOMEM, 500, "internal_error"},
        {RG_EIO, 500, "internal_error"},     {RG_EINTERNAL, 500, "internal_error"},
    };
    for (size_t i = 0; i < sizeof want / sizeof want[0]; i++) {
        int k = want[i].status_code;
        CHECK(rd_err_status(k) == want[i].http, "%s: %d", rg_status_str(k), rd_err_status(k));
        CHECK(strcmp(rd_err_type(k), want[i].type) == 0, "%s: %s", rg_status_str(k),
              rd_err_type(k));
    }
    CHECK(rd_err_status(12345) == 500 && strcmp(rd_err_type(12345), "internal_error") == 0,
          "an unknown kind is the server's fault");
}

static void test_rows(void)
{
    int kind, status, n = 0;
    const char *type;
    for (int i = 0; rd_err_row(i, &kind, &status, &type) == 0; i++, n++) {
        CHECK(kind != 0, "row %d: kind 0 is success, not an error", i);
        CHECK(status >= 400 && status <= 599, "row %d: status %d", i, status);
        CHECK(rd_err_status(kind) == status && strcmp(rd_err_type(kind), type) == 0,
              "row %d: kind %d has another row before it", i, kind);
        for (int j = 0; j < i; j++) {
            int k2, s2;
            const char *t2;
            rd_err_row(j, &k2, &s2, &t2);
            CHECK(k2 != kind, "rows %d and %d: kind %d twice", j, i, kind);
        }
    }
    CHECK(n >= 14, "%d rows", n);
    /* statuses decided elsewhere: libmicrohttpd, the WebSocket handshake */
    CHECK(rd_err_of_status(426) == RD_E_UPGRADE, "426");
    CHECK(rd_err_of_status(405) == RD_E_METHOD, "405");
    CHECK(rd_err_of_status(400) == RD_E_INVALID, "400");
    CHECK(rd_err_of_status(413) == RD_E_TOO_LARGE, "413 is the body's kind, not the URI's");
    CHECK(rd_err_of_status(500) == RD_E_INTERNAL, "500");
    CHECK(rd_err_of_status(418) == RD_E_INVALID && rd_err_of_status(599) == RD_E_INTERNAL,
          "statuses without a row");
}

static void test_json(void)
{
    size_t len;
    char *txt = rd_err_json(RD_E_OVERLOADED, "server: \"busy\"", &len);
    cJSON *root = txt ? cJSON_ParseWithLength(txt, len) : NULL;
    const cJSON *e = cJSON_GetObjectItemCaseSensitive(root, "error");
    const cJSON *code = cJSON_GetObjectItemCaseSensitive(e, "code");
    const cJSON *type = cJSON_GetObjectItemCaseSensitive(e, "type");
    const cJSON *msg = cJSON_GetObjectItemCaseSensitive(e, "message");
    CHECK(cJSON_IsNumber(code) && code->valueint == 503, "%s", txt ? txt : "(null)");
    CHECK(cJSON_IsString(type) && strcmp(type->valuestring, "overloaded") == 0, "%s", txt);
    CHECK(cJSON_IsString(msg) && strcmp(msg->valuestring, "server: \"busy\"") == 0, "%s", txt);
    cJSON_Delete(root);
    free(txt);
}

int main(void)
{
    RUN(test_library_statuses);
    RUN(test_rows);
    RUN(test_json);
    TEST_END();
}
