/* A minimal codec shim in C (docs/iut-protocol.md): hello, shutdown, mode.pack, mode.unpack and
 * crc32; every other op answers `unsupported`, which the suite reports as skipped. Reads one JSON
 * request per line on stdin, writes one reply per line on stdout (cJSON, Debian's libcjson-dev).
 *
 *   make -C examples/c && dex3-conformance run --iut process:examples/c/build/codec_shim
 *
 * Written from the docs: replace the op functions' bodies with calls into your codec. */
#include <cjson/cJSON.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct error { const char *kind; char message[160]; };

static int fail(struct error *e, const char *kind, const char *message)
{
    e->kind = kind;
    snprintf(e->message, sizeof e->message, "%s", message);
    return -1;
}

/* An integer argument in [lo, hi]: a JSON number with no fraction (3.0 is 3), never true/false. */
static int int_arg(const cJSON *args, const char *name, long lo, long hi, long *out, struct error *e)
{
    char msg[160];
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(args, name);
    if (!v) {
        snprintf(msg, sizeof msg, "missing argument '%s'", name);
        return fail(e, "invalid", msg);
    }
    if (!cJSON_IsNumber(v) || v->valuedouble != floor(v->valuedouble)) {
        snprintf(msg, sizeof msg, "%s must be an integer", name);
        return fail(e, "invalid", msg);
    }
    if (v->valuedouble < (double)lo || v->valuedouble > (double)hi) {
        snprintf(msg, sizeof msg, "%s %.17g outside %ld..%ld", name, v->valuedouble, lo, hi);
        return fail(e, "range", msg);
    }
    *out = (long)v->valuedouble;
    return 0;
}

static int mode_pack(const cJSON *args, cJSON *result, struct error *e)
{
    long id, status, timeout;
    if (int_arg(args, "motor_id", 0, 15, &id, e) || int_arg(args, "status", 0, 7, &status, e) ||
        int_arg(args, "timeout", 0, 1, &timeout, e))
        return -1;
    cJSON_AddNumberToObject(result, "mode", (double)(id | status << 4 | timeout << 7));
    return 0;
}

static int mode_unpack(const cJSON *args, cJSON *result, struct error *e)
{
    long mode;
    if (int_arg(args, "mode", 0, 255, &mode, e))
        return -1;
    cJSON_AddNumberToObject(result, "motor_id", (double)(mode & 0x0F));
    cJSON_AddNumberToObject(result, "status", (double)((mode >> 4) & 0x07));
    cJSON_AddNumberToObject(result, "timeout", (double)(mode >> 7));
    return 0;
}

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* Unitree's crc32_core: little-endian 32-bit words, init 0xFFFFFFFF, polynomial 0x04C11DB7, MSB
 * first, no reflection, no final xor. */
static int crc32(const cJSON *args, cJSON *result, struct error *e)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(args, "data");
    if (!cJSON_IsString(v))
        return fail(e, "invalid", "data must be a hex string");
    const char *hex = v->valuestring;
    size_t n = strlen(hex);
    if (n % 2)
        return fail(e, "invalid", "data has an odd number of hex digits");
    for (size_t i = 0; i < n; i++)
        if (hexval(hex[i]) < 0)
            return fail(e, "invalid", "data holds a character that is not a hex digit");
    if ((n / 2) % 4)
        return fail(e, "length", "data is not a whole number of 32-bit words");
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t w = 0; w < n / 8; w++) {
        uint32_t word = 0;
        for (int b = 0; b < 4; b++) {
            const char *p = hex + 8 * w + 2 * b;
            word |= (uint32_t)(hexval(p[0]) << 4 | hexval(p[1])) << (8 * b);
        }
        for (int bit = 31; bit >= 0; bit--) {
            uint32_t top = crc >> 31;
            crc <<= 1;
            if (top ^ ((word >> bit) & 1u))
                crc ^= 0x04C11DB7u;
        }
    }
    cJSON_AddNumberToObject(result, "crc", (double)crc);
    return 0;
}

static const struct { const char *name; int (*fn)(const cJSON *, cJSON *, struct error *); } OPS[] = {
    {"mode.pack", mode_pack}, {"mode.unpack", mode_unpack}, {"crc32", crc32},
};
#define N_OPS (sizeof OPS / sizeof OPS[0])

/* The reply to one request line; *stop set after `shutdown`. */
static cJSON *reply(const char *line, int *stop)
{
    cJSON *out = cJSON_CreateObject();
    cJSON *req = cJSON_Parse(line);
    struct error e = {0};
    const cJSON *id = req ? cJSON_GetObjectItemCaseSensitive(req, "id") : NULL;
    cJSON_AddItemToObject(out, "id", id ? cJSON_Duplicate(id, 1) : cJSON_CreateNull());
    if (!cJSON_IsObject(req)) {
        fail(&e, "invalid", "request line is not a JSON object");
    } else {
        const cJSON *op = cJSON_GetObjectItemCaseSensitive(req, "op");
        const cJSON *args = cJSON_GetObjectItemCaseSensitive(req, "args");
        cJSON *result = cJSON_CreateObject();
        int rc = -1;
        if (!cJSON_IsString(op) || (args && !cJSON_IsObject(args))) {
            fail(&e, "invalid", "op must be a string, args an object");
        } else if (!strcmp(op->valuestring, "hello")) {
            const char *names[N_OPS + 2] = {"hello", "shutdown"};
            for (size_t i = 0; i < N_OPS; i++)
                names[i + 2] = OPS[i].name;
            cJSON_AddStringToObject(result, "name", "example-c-shim");
            cJSON_AddStringToObject(result, "version", "1");
            cJSON_AddItemToObject(result, "ops", cJSON_CreateStringArray(names, (int)(N_OPS + 2)));
            rc = 0;
        } else if (!strcmp(op->valuestring, "shutdown")) {
            *stop = 1;
            rc = 0;
        } else {
            fail(&e, "unsupported", "op not implemented");
            for (size_t i = 0; i < N_OPS; i++)
                if (!strcmp(op->valuestring, OPS[i].name))
                    rc = OPS[i].fn(args, result, &e);
        }
        if (rc == 0) {
            cJSON_AddTrueToObject(out, "ok");
            cJSON_AddItemToObject(out, "result", result);
            cJSON_Delete(req);
            return out;
        }
        cJSON_Delete(result);
    }
    cJSON_Delete(req);
    cJSON_AddFalseToObject(out, "ok");
    cJSON *err = cJSON_AddObjectToObject(out, "error");
    cJSON_AddStringToObject(err, "kind", e.kind);
    cJSON_AddStringToObject(err, "message", e.message);
    return out;
}

int main(void)
{
    char *line = NULL;
    size_t cap = 0;
    ssize_t n;
    int stop = 0;
    while (!stop && (n = getline(&line, &cap, stdin)) != -1) {
        if (strspn(line, " \t\r\n") == (size_t)n)
            continue; /* a blank line is not a request */
        cJSON *out = reply(line, &stop);
        char *text = cJSON_PrintUnformatted(out);
        fputs(text, stdout);
        fputc('\n', stdout);
        fflush(stdout);
        free(text);
        cJSON_Delete(out);
    }
    free(line);
    return 0;
}
