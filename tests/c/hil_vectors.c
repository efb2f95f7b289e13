/* Runs tests/fixtures/hil_vectors.txt against the C pair (format: tests/hil_make_vectors.py).
 *     hil_vectors PATH/vectors.txt     prints each failure as "NAME: what" and exits 1 if any
 * Compiled and run by tests/test_hil_c.py (also with -fsanitize=address,undefined). */
#include "smsi_rig_link.h"

#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures, checks;
static char current[128];

static void fail(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    printf("%s: ", current);
    vprintf(fmt, ap);
    printf("\n");
    va_end(ap);
    failures++;
}

static size_t unhex(const char *s, uint8_t *out, size_t cap) {
    size_t n = 0;
    if (strcmp(s, "-") == 0) return 0;
    while (s[0] && s[1] && n < cap) {
        unsigned v;
        if (sscanf(s, "%2x", &v) != 1) break;
        out[n++] = (uint8_t)v;
        s += 2;
    }
    return n;
}

static uint64_t u64(const char *s) { return strtoull(s, NULL, 10); }

/* ---- digests -------------------------------------------------------------------------------------- */
static void hex32(const uint8_t *d, size_t n, char *out) {
    for (size_t i = 0; i < n; i++) sprintf(out + 2 * i, "%02x", d[i]);
}

static uint8_t big[1 << 20];

static void check_digest(char **t, int nt) {
    uint8_t key[256], digest[32];
    char text[65];
    size_t kn, mn, cmp = 32;
    checks++;
    if (strcmp(t[0], "sha256") == 0 && nt == 3) {
        mn = unhex(t[1], big, sizeof big);
        smsi_sha256(big, mn, digest);
        snprintf(current, sizeof current, "sha256 of %zu bytes", mn);
    } else if (strcmp(t[0], "sha256_repeat") == 0 && nt == 4) {
        uint8_t b;
        unhex(t[1], &b, 1);
        mn = (size_t)u64(t[2]);
        memset(big, b, mn);
        smsi_sha256(big, mn, digest);
        snprintf(current, sizeof current, "sha256 of %zu x %s", mn, t[1]);
    } else if (strcmp(t[0], "hkdf") == 0 && nt == 6) {
        static uint8_t salt[256], info[256], okm[512];
        char okm_hex[1025];
        size_t sn, in_, ln = (size_t)u64(t[4]);
        kn = unhex(t[1], key, sizeof key);
        sn = unhex(t[2], salt, sizeof salt);
        in_ = unhex(t[3], info, sizeof info);
        snprintf(current, sizeof current, "hkdf of %zu bytes to %zu", kn, ln);
        if (ln > sizeof okm || smsi_hkdf_sha256(key, kn, salt, sn, info, in_, okm, ln) != 0) {
            fail("hkdf refused");
            return;
        }
        hex32(okm, ln, okm_hex);
        if (strcmp(okm_hex, t[5]) != 0) fail("okm %s, expected %s", okm_hex, t[5]);
        return;
    } else if (strcmp(t[0], "keys") == 0 && nt == 7) {
        uint8_t hk[32], ka[32], kr[32];
        char a[65], b[65], c[65];
        kn = unhex(t[1], key, sizeof key);
        snprintf(current, sizeof current, "keys of a %zu-byte key", kn);
        smsi_hello_key(key, kn, hk);
        smsi_session_keys(key, kn, u64(t[2]), u64(t[3]), ka, kr);
        hex32(hk, 32, a); hex32(ka, 32, b); hex32(kr, 32, c);
        if (strcmp(a, t[4]) || strcmp(b, t[5]) || strcmp(c, t[6])) fail("key schedule differs");
        return;
    } else if (strcmp(t[0], "hmac") == 0 && nt == 5) {
        kn = unhex(t[1], key, sizeof key);
        mn = unhex(t[2], big, sizeof big);
        cmp = (size_t)u64(t[4]);
        smsi_hmac_sha256(key, kn, big, mn, digest);
        snprintf(current, sizeof current, "hmac key %zu bytes, message %zu bytes", kn, mn);
    } else {
        snprintf(current, sizeof current, "%s", t[0]);
        fail("unknown statement");
        return;
    }
    hex32(digest, cmp, text);
    if (strncmp(text, t[nt == 5 ? 3 : nt - 1], 2 * cmp) != 0) fail("digest %s, expected %s", text, t[nt == 5 ? 3 : nt - 1]);
}

/* ---- codec cases ---------------------------------------------------------------------------------- */
static int field_check(const smsi_datagram *d, char **t, int nt) {
    const smsi_report *r = &d->report;
    const smsi_welcome *w = &d->welcome;
    int welcome = d->header.type == SMSI_WELCOME, start = d->header.type == SMSI_START;
    const char *f = t[1];
    double real;
    int is_real = 1;
    uint64_t whole = 0;
    if (strcmp(f, "counters") == 0) {
        for (int i = 0; i < SMSI_N_COUNTERS; i++)
            if (2 + i >= nt || r->counters[i] != (uint32_t)u64(t[2 + i])) return 0;
        return 1;
    }
#define REAL(name, expr) else if (strcmp(f, name) == 0) real = (expr)
#define WHOLE(name, expr) else if (strcmp(f, name) == 0) { whole = (expr); is_real = 0; }
    if (0) {}
    REAL("torque", d->command.torque); REAL("sim_time", d->command.sim_time); REAL("step", d->command.step);
    REAL("hub_angle", r->hub_angle); REAL("hub_rate", r->hub_rate); REAL("tip_deflection", r->tip_deflection);
    REAL("tip_arc", r->tip_arc); REAL("applied_torque", r->applied_torque);
    WHOLE("flags", d->start.flags)
    WHOLE("echo_time_ns", start ? d->start.echo_time_ns : d->command.echo_time_ns)
    WHOLE("hello_nonce", w->hello_nonce) WHOLE("tick_ns", w->tick_ns) WHOLE("watchdog_us", w->watchdog_us)
    WHOLE("max_age_us", w->max_age_us) WHOLE("ack_seq", r->ack_seq)
    WHOLE("ack_time_ns", r->ack_time_ns) WHOLE("dwell_ns", r->dwell_ns) WHOLE("sample_age_ns", r->sample_age_ns)
    WHOLE("sample_time_ns", r->sample_time_ns) WHOLE("status", welcome ? w->status : r->status)
    WHOLE("fault", welcome ? w->fault : r->fault)
    WHOLE("fault_time_ns", welcome ? w->fault_time_ns : r->fault_time_ns)
    else return 0;
    return is_real ? real == strtod(t[2], NULL) : whole == u64(t[2]);
}

typedef struct { uint8_t key[256]; size_t key_len; uint8_t bytes[SMSI_MAX_DATAGRAM * 2]; size_t n;
                 char result[32]; uint64_t head[5]; int has_head; char *fields[32][16]; int nf[32]; int n_fields; } case_t;

static void run_case(case_t *c) {
    smsi_datagram d;
    smsi_result r = smsi_decode(c->key, c->key_len, c->bytes, c->n, &d);
    checks++;
    if (strcmp(smsi_result_name(r), c->result) != 0) {
        fail("decoded %s, expected %s", smsi_result_name(r), c->result);
        return;
    }
    if (r != SMSI_OK) return;
    if (c->has_head && (d.header.type != c->head[0] || d.header.session != c->head[1] ||
                        d.header.sequence != c->head[2] || d.header.time_ns != c->head[3] ||
                        d.header.payload_length != c->head[4]))
        fail("header differs");
    for (int i = 0; i < c->n_fields; i++)
        if (!field_check(&d, c->fields[i], c->nf[i])) fail("field %s differs", c->fields[i][1]);
    {
        uint8_t again[SMSI_MAX_DATAGRAM];
        size_t n = smsi_encode(c->key, c->key_len, &d, again, sizeof again);
        if (n != c->n || memcmp(again, c->bytes, n) != 0) fail("re-encoding gives other bytes");
    }
}

/* ---- rig scripts ---------------------------------------------------------------------------------- */
static uint64_t nonces[16];
static int n_nonces, next_nonce;
static int script_random(void *ctx, uint8_t *out, size_t n) {
    uint64_t v;
    (void)ctx;
    if (n != 8 || next_nonce >= n_nonces) return -1;
    v = nonces[next_nonce++];
    for (int i = 0; i < 8; i++) out[i] = (uint8_t)(v >> (8 * i));
    return 0;
}

static const char *action_name(int a) {
    static const char *names[] = {"dropped", "welcome", "busy", "session", "retry", "command", "bye", "no_random",
                                  "late"};
    return a >= 0 && a < 9 ? names[a] : "?";
}

static smsi_rig_link link_;
static uint8_t script_key[256];
static size_t script_key_len;
static uint64_t hello_of_nr[64], hello_of_na[64];
static int n_hello_of;

static uint64_t hello_of(uint64_t nr) {
    for (int i = n_hello_of - 1; i >= 0; i--)
        if (hello_of_nr[i] == nr) return hello_of_na[i];
    return 0;
}

static void script_step(char **t, int nt) {
    uint8_t buf[SMSI_MAX_DATAGRAM];
    checks++;
    if (strcmp(t[0], "key") == 0) script_key_len = unhex(t[1], script_key, sizeof script_key);
    else if (strcmp(t[0], "nonces") == 0) {
        n_nonces = 0; next_nonce = 0; n_hello_of = 0;
        for (int i = 1; i < nt && n_nonces < 16; i++) nonces[n_nonces++] = u64(t[i]);
    } else if (strcmp(t[0], "rig") == 0) {
        if (smsi_rig_link_init(&link_, script_key, script_key_len, (uint32_t)u64(t[1]), u64(t[2]), u64(t[3]),
                               script_random, NULL, (uint32_t)u64(t[4])) != 0)
            fail("init refused");
    } else if (strcmp(t[0], "sample") == 0) {
        smsi_sample s = {u64(t[1]), u64(t[2]), strtod(t[3], NULL), strtod(t[4], NULL), strtod(t[5], NULL),
                         strtod(t[6], NULL), strtod(t[7], NULL), (uint32_t)u64(t[8])};
        smsi_rig_link_set_sample(&link_, &s);
    } else if (strcmp(t[0], "recv") == 0) {
        size_t n = unhex(t[2], buf, sizeof buf);
        int a = smsi_rig_link_receive(&link_, buf, n, u64(t[1]));
        if (strcmp(action_name(a), t[3]) != 0 ||
            (a == SMSI_ACT_DROPPED && (nt < 5 || strcmp(smsi_result_name(link_.last_drop), t[4]) != 0)))
            fail("recv at %s: %s %s, expected %s %s", t[1], action_name(a),
                 a == SMSI_ACT_DROPPED ? smsi_result_name(link_.last_drop) : "", t[3], nt > 4 ? t[4] : "");
    } else if (strcmp(t[0], "reply") == 0 || strcmp(t[0], "report") == 0) {
        uint64_t now = u64(t[1]), x;
        uint8_t ka[32], kr[32];
        uint32_t status, fault;
        smsi_header h;
        smsi_datagram d;
        size_t n = t[0][3] == 'l' ? smsi_rig_link_reply(&link_, now, buf, sizeof buf)
                                  : smsi_rig_link_report(&link_, now, buf, sizeof buf);
        if (!n || smsi_peek(buf, n, &h) != SMSI_OK) {
            fail("%s at %s: not a valid datagram", t[0], t[1]);
            return;
        }
        if (h.type == SMSI_WELCOME && n_hello_of < 64) {
            hello_of_nr[n_hello_of] = h.session;
            hello_of_na[n_hello_of++] = u64(t[4]);
        }
        smsi_session_keys(script_key, script_key_len, hello_of(h.session), h.session, ka, kr);
        if (smsi_decode(kr, 32, buf, n, &d) != SMSI_OK) {
            fail("%s at %s: does not decode with the session's rig key", t[0], t[1]);
            return;
        }
        x = d.header.type == SMSI_WELCOME ? d.welcome.hello_nonce : d.report.ack_seq;
        status = d.header.type == SMSI_WELCOME ? d.welcome.status : d.report.status;
        fault = d.header.type == SMSI_WELCOME ? d.welcome.fault : d.report.fault;
        if (d.header.type != u64(t[2]) || d.header.session != u64(t[3]) || x != u64(t[4]) || status != u64(t[5]) ||
            fault != u64(t[6]))
            fail("%s at %s: type %u session %" PRIu64 " x %" PRIu64 " status %" PRIu32 " fault %" PRIu32
                 ", expected %s %s %s %s %s", t[0], t[1], d.header.type, d.header.session, x, status, fault,
                 t[2], t[3], t[4], t[5], t[6]);
        if (d.header.time_ns != now ||
            (d.header.type == SMSI_REPORT && memcmp(d.report.counters, link_.counters, sizeof link_.counters) != 0))
            fail("%s at %s: header time or counters wrong", t[0], t[1]);
    } else if (strcmp(t[0], "poll") == 0) {
        int got = smsi_rig_link_poll(&link_, u64(t[1]));
        if (got != (int)u64(t[2])) fail("poll at %s gave %d, expected %s", t[1], got, t[2]);
    } else if (strcmp(t[0], "latch") == 0)
        (void)smsi_rig_link_latch(&link_, (uint32_t)u64(t[2]), u64(t[1]));
    else if (strcmp(t[0], "torque") == 0) {
        if (smsi_rig_link_torque(&link_) != strtod(t[1], NULL))
            fail("torque %.17g, expected %s", smsi_rig_link_torque(&link_), t[1]);
    } else if (strcmp(t[0], "counters") == 0) {
        for (int i = 0; i < SMSI_N_COUNTERS; i++)
            if (1 + i >= nt || link_.counters[i] != (uint32_t)u64(t[1 + i])) {
                fail("counter %d is %" PRIu32 ", expected %s", i, link_.counters[i], 1 + i < nt ? t[1 + i] : "?");
                break;
            }
    } else
        fail("unknown statement %s", t[0]);
}

/* ---- the file ------------------------------------------------------------------------------------- */
int main(int argc, char **argv) {
    static char line[16384], copy[32][16384];
    static case_t c;
    FILE *f;
    int mode = 0;       /* 0 none, 1 case, 2 script */
    int cases = 0, scripts = 0;
    if (argc != 2 || !(f = fopen(argv[1], "r"))) {
        fprintf(stderr, "usage: hil_vectors vectors.txt\n");
        return 2;
    }
    while (fgets(line, sizeof line, f)) {
        char *t[40];
        int nt = 0;
        char *hash = strchr(line, '#');
        if (hash) *hash = 0;
        for (char *tok = strtok(line, " \t\r\n"); tok && nt < 40; tok = strtok(NULL, " \t\r\n")) t[nt++] = tok;
        if (!nt) continue;
        if (strcmp(t[0], "case") == 0) {
            memset(&c, 0, sizeof c);
            snprintf(current, sizeof current, "%s", t[1]);
            mode = 1;
        } else if (strcmp(t[0], "script") == 0) {
            snprintf(current, sizeof current, "%s", t[1]);
            mode = 2;
        } else if (strcmp(t[0], "end") == 0) {
            if (mode == 1) { run_case(&c); cases++; }
            else scripts++;
            mode = 0;
        } else if (mode == 1) {
            if (strcmp(t[0], "key") == 0) c.key_len = unhex(t[1], c.key, sizeof c.key);
            else if (strcmp(t[0], "bytes") == 0) c.n = unhex(t[1], c.bytes, sizeof c.bytes);
            else if (strcmp(t[0], "result") == 0) snprintf(c.result, sizeof c.result, "%s", t[1]);
            else if (strcmp(t[0], "header") == 0) {
                for (int i = 0; i < 5; i++) c.head[i] = u64(t[1 + i]);
                c.has_head = 1;
            } else if (strcmp(t[0], "field") == 0 && c.n_fields < 32) {
                int k = c.n_fields++;
                char *p = copy[k];
                c.nf[k] = nt < 16 ? nt : 16;
                for (int i = 0; i < c.nf[k]; i++) {
                    size_t len = strlen(t[i]) + 1;
                    memcpy(p, t[i], len);
                    c.fields[k][i] = p;
                    p += len;
                }
            }
        } else if (mode == 2) {
            script_step(t, nt);
        } else {
            check_digest(t, nt);
        }
    }
    fclose(f);
    printf("hil_vectors: %d cases, %d scripts, %d checks, %d failures\n", cases, scripts, checks, failures);
    return failures ? 1 : 0;
}
