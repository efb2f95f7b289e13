/* smsi rig link, protocol version 1: the rig's end, in portable C99 (no dependencies, no allocation).
 *
 * The datagram layout is specified byte by byte in the smsi README ("The rig link, byte by byte") and
 * implemented in Python by fmus/hil/protocol.py; both are checked against fmus/hil/vectors.txt.
 * This pair has its own SHA-256 (FIPS 180-4) and HMAC-SHA256 (RFC 2104), the codec of every message
 * type, the anti-replay sequence window and the rig's session state machine with the latching
 * watchdog (the rules of fmus/hil/rig_link.py, same vectors).
 *
 * A firmware main loop, in outline:
 *
 *     smsi_rig_link link;
 *     smsi_rig_link_init(&link, key, key_len, tick_ns, watchdog_ns, trng_u64, NULL);
 *     every tick:   if (smsi_rig_link_poll(&link, now)) send(peer, report(...));   // watchdog
 *                   drive(saturate(smsi_rig_link_torque(&link)));  read sensors;
 *                   smsi_rig_link_set_sample(&link, &sample);
 *                   if a limit switch is pressed: smsi_rig_link_latch(&link, SMSI_FAULT_LIMIT, now);
 *     per datagram: action = smsi_rig_link_receive(&link, buf, n, now);
 *                   if (action == SMSI_ACT_SESSION) home the rig, set the sample;
 *                   if (action != SMSI_ACT_DROPPED) send(from, buf2, smsi_rig_link_reply(&link, now, buf2, sizeof buf2));
 *
 * random_u64 must come from a real entropy source on a rig: session ids are what keeps datagrams of an
 * earlier session from being replayed into this one.
 */
#ifndef SMSI_RIG_LINK_H
#define SMSI_RIG_LINK_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SMSI_LINK_VERSION 1
#define SMSI_HEADER_SIZE 36
#define SMSI_TAG_SIZE 32
#define SMSI_MAX_DATAGRAM 512
#define SMSI_FLAG_SIGNED 0x01u
#define SMSI_WINDOW 64
#define SMSI_HELLO_MEMORY 64
#define SMSI_N_COUNTERS 12

/* message types */
enum { SMSI_HELLO = 1, SMSI_WELCOME = 2, SMSI_COMMAND = 3, SMSI_REPORT = 4, SMSI_BYE = 5 };
/* payload sizes */
enum { SMSI_HELLO_SIZE = 8, SMSI_COMMAND_SIZE = 32, SMSI_REPORT_SIZE = 136, SMSI_WELCOME_SIZE = 152,
       SMSI_BYE_SIZE = 0 };
#define SMSI_HELLO_RESET_FAULT 0x01u
/* REPORT status bits */
#define SMSI_STATUS_ACTIVE 0x01u
#define SMSI_STATUS_FAULT 0x02u
#define SMSI_STATUS_LIMIT 0x04u
#define SMSI_STATUS_SATURATED 0x08u
#define SMSI_STATUS_BUSY 0x10u
#define SMSI_STATUS_CLOSED 0x20u
/* fault codes */
enum { SMSI_FAULT_NONE = 0, SMSI_FAULT_WATCHDOG = 1, SMSI_FAULT_LIMIT = 2, SMSI_FAULT_SHUTDOWN = 3 };

/* SMSI_OK, or why a datagram is dropped (the order of the counters after sent, received, lost) */
typedef enum {
    SMSI_OK = 0, SMSI_DROP_TRUNCATED, SMSI_DROP_MALFORMED, SMSI_DROP_UNSIGNED, SMSI_DROP_BAD_TAG,
    SMSI_DROP_WRONG_SESSION, SMSI_DROP_LATE, SMSI_DROP_DUPLICATE, SMSI_DROP_OUT_OF_ORDER, SMSI_DROP_REPLAYED
} smsi_result;
/* counters, in the order a REPORT carries them */
enum { SMSI_C_SENT = 0, SMSI_C_RECEIVED = 1, SMSI_C_LOST = 2 };   /* then SMSI_C_LOST + reason */

const char *smsi_result_name(smsi_result r);     /* "ok", "truncated", ..., "replayed" */

/* ---- SHA-256 and HMAC-SHA256 -------------------------------------------------------------------- */
typedef struct { uint32_t h[8]; uint64_t length; uint8_t block[64]; size_t used; } smsi_sha256_ctx;
void smsi_sha256_init(smsi_sha256_ctx *c);
void smsi_sha256_update(smsi_sha256_ctx *c, const uint8_t *data, size_t n);
void smsi_sha256_final(smsi_sha256_ctx *c, uint8_t out[32]);
void smsi_sha256(const uint8_t *data, size_t n, uint8_t out[32]);
void smsi_hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *data, size_t n, uint8_t out[32]);

/* ---- the codec ------------------------------------------------------------------------------------ */
typedef struct {
    uint8_t version, type, flags;
    uint64_t session, sequence, time_ns;
    uint16_t payload_length;
} smsi_header;

typedef struct {
    uint64_t ack_seq, ack_time_ns;
    uint32_t dwell_ns, sample_age_ns;
    uint64_t sample_time_ns;
    uint32_t status, fault;
    uint64_t fault_time_ns;
    double hub_angle, hub_rate, tip_deflection, tip_arc, applied_torque;
    uint32_t counters[SMSI_N_COUNTERS];
} smsi_report;

typedef struct {
    smsi_header header;
    uint32_t hello_flags;                              /* HELLO */
    uint64_t hello_nonce; uint32_t tick_ns, watchdog_us; /* WELCOME (+ report) */
    uint64_t echo_time_ns; double torque, sim_time, step; /* COMMAND */
    smsi_report report;                                /* REPORT, WELCOME */
} smsi_datagram;

/* Decode and authenticate: SMSI_OK, or the first failure in the order the README states. */
smsi_result smsi_decode(const uint8_t *key, size_t key_len, const uint8_t *buf, size_t n, smsi_datagram *out);
/* Encode d (its header.type, session, sequence, time_ns; the payload from the type) signed into buf;
 * the length, or 0 if cap is too small or the type unknown. */
size_t smsi_encode(const uint8_t *key, size_t key_len, const smsi_datagram *d, uint8_t *buf, size_t cap);

/* ---- the sequence window -------------------------------------------------------------------------- */
typedef struct { uint64_t newest, seen; } smsi_window;
void smsi_window_init(smsi_window *w, uint64_t newest);
smsi_result smsi_window_verdict(const smsi_window *w, uint64_t seq);
uint64_t smsi_window_accept(smsi_window *w, uint64_t seq);   /* the numbers skipped (lost) */

/* ---- the rig's link ------------------------------------------------------------------------------- */
enum { SMSI_IDLE = 0, SMSI_PENDING, SMSI_ACTIVE, SMSI_CLOSED };
enum { SMSI_ACT_DROPPED = 0, SMSI_ACT_SESSION, SMSI_ACT_RETRY, SMSI_ACT_BUSY, SMSI_ACT_COMMAND, SMSI_ACT_BYE };

typedef struct {
    uint64_t time_ns, taken_ns;            /* rig time of the sample (since the session started); clock */
    double hub_angle, hub_rate, tip_deflection, tip_arc, applied_torque;
    uint32_t status;                       /* SMSI_STATUS_LIMIT / SMSI_STATUS_SATURATED */
} smsi_sample;

typedef struct {
    uint8_t key[64]; size_t key_len;       /* keys longer than 64 bytes are hashed, as HMAC does */
    uint32_t tick_ns; uint64_t watchdog_ns;
    uint64_t (*random_u64)(void *ctx); void *rng_ctx;
    uint32_t counters[SMSI_N_COUNTERS];
    int state;
    uint64_t session, session_start_ns, hello_nonce;
    smsi_window window;
    uint64_t hellos[SMSI_HELLO_MEMORY]; unsigned n_hellos, next_hello;
    uint64_t sequence;
    double command_torque; uint64_t command_seq, last_applied_ns;
    uint32_t fault; uint64_t fault_time_ns;
    uint64_t ack_seq, ack_time_ns, ack_received_ns;
    int reply_kind;                        /* 0 report, 1 welcome, 2 busy */
    uint64_t busy_nonce, busy_seq, busy_time_ns, busy_received_ns;
    smsi_result last_drop;
    smsi_sample sample;
} smsi_rig_link;

void smsi_rig_link_init(smsi_rig_link *l, const uint8_t *key, size_t key_len, uint32_t tick_ns,
                        uint64_t watchdog_ns, uint64_t (*random_u64)(void *), void *rng_ctx);
int smsi_rig_link_receive(smsi_rig_link *l, const uint8_t *buf, size_t n, uint64_t now_ns);
size_t smsi_rig_link_reply(smsi_rig_link *l, uint64_t now_ns, uint8_t *buf, size_t cap);
size_t smsi_rig_link_report(smsi_rig_link *l, uint64_t now_ns, uint8_t *buf, size_t cap);
int smsi_rig_link_poll(smsi_rig_link *l, uint64_t now_ns);
void smsi_rig_link_latch(smsi_rig_link *l, uint32_t code, uint64_t now_ns);
double smsi_rig_link_torque(const smsi_rig_link *l);
void smsi_rig_link_set_sample(smsi_rig_link *l, const smsi_sample *s);

#ifdef __cplusplus
}
#endif
#endif
