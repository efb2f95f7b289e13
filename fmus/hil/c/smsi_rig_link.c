/* smsi rig link, protocol version 1: the rig's end in portable C99. See smsi_rig_link.h. */
#include "smsi_rig_link.h"

#include <string.h>

/* ---- little-endian fields ------------------------------------------------------------------------- */
static void put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put32(uint8_t *p, uint32_t v) { for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i)); }
static void put64(uint8_t *p, uint64_t v) { for (int i = 0; i < 8; i++) p[i] = (uint8_t)(v >> (8 * i)); }
static void putf64(uint8_t *p, double d) { uint64_t v; memcpy(&v, &d, 8); put64(p, v); }
static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t get32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static uint64_t get64(const uint8_t *p) { return (uint64_t)get32(p) | ((uint64_t)get32(p + 4) << 32); }
static double getf64(const uint8_t *p) { uint64_t v = get64(p); double d; memcpy(&d, &v, 8); return d; }
static int is_finite(double d) { return d == d && d - d == 0.0; }     /* not NaN, not +-inf */

const char *smsi_result_name(smsi_result r) {
    static const char *names[] = {"ok", "truncated", "malformed", "unsigned", "bad_tag", "wrong_session",
                                  "late", "duplicate", "out_of_order", "replayed"};
    return (unsigned)r < sizeof names / sizeof names[0] ? names[r] : "?";
}

/* ---- SHA-256 (FIPS 180-4) ------------------------------------------------------------------------- */
static const uint32_t K256[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2};

static uint32_t ror(uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }

static void sha256_block(uint32_t h[8], const uint8_t *b) {
    uint32_t w[64], a, bb, c, d, e, f, g, hh;
    for (int i = 0; i < 16; i++)
        w[i] = ((uint32_t)b[4 * i] << 24) | ((uint32_t)b[4 * i + 1] << 16) | ((uint32_t)b[4 * i + 2] << 8) | b[4 * i + 3];
    for (int i = 16; i < 64; i++) {
        uint32_t s0 = ror(w[i - 15], 7) ^ ror(w[i - 15], 18) ^ (w[i - 15] >> 3);
        uint32_t s1 = ror(w[i - 2], 17) ^ ror(w[i - 2], 19) ^ (w[i - 2] >> 10);
        w[i] = w[i - 16] + s0 + w[i - 7] + s1;
    }
    a = h[0]; bb = h[1]; c = h[2]; d = h[3]; e = h[4]; f = h[5]; g = h[6]; hh = h[7];
    for (int i = 0; i < 64; i++) {
        uint32_t t1 = hh + (ror(e, 6) ^ ror(e, 11) ^ ror(e, 25)) + ((e & f) ^ (~e & g)) + K256[i] + w[i];
        uint32_t t2 = (ror(a, 2) ^ ror(a, 13) ^ ror(a, 22)) + ((a & bb) ^ (a & c) ^ (bb & c));
        hh = g; g = f; f = e; e = d + t1; d = c; c = bb; bb = a; a = t1 + t2;
    }
    h[0] += a; h[1] += bb; h[2] += c; h[3] += d; h[4] += e; h[5] += f; h[6] += g; h[7] += hh;
}

void smsi_sha256_init(smsi_sha256_ctx *c) {
    static const uint32_t h0[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                   0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
    memcpy(c->h, h0, sizeof h0);
    c->length = 0;
    c->used = 0;
}

void smsi_sha256_update(smsi_sha256_ctx *c, const uint8_t *data, size_t n) {
    c->length += (uint64_t)n;
    while (n > 0) {
        size_t take = 64 - c->used < n ? 64 - c->used : n;
        memcpy(c->block + c->used, data, take);
        c->used += take;
        data += take;
        n -= take;
        if (c->used == 64) {
            sha256_block(c->h, c->block);
            c->used = 0;
        }
    }
}

void smsi_sha256_final(smsi_sha256_ctx *c, uint8_t out[32]) {
    uint64_t bits = c->length * 8;
    uint8_t pad = 0x80, zero = 0, len[8];
    smsi_sha256_update(c, &pad, 1);
    while (c->used != 56) smsi_sha256_update(c, &zero, 1);
    for (int i = 0; i < 8; i++) len[i] = (uint8_t)(bits >> (56 - 8 * i));
    smsi_sha256_update(c, len, 8);
    for (int i = 0; i < 8; i++) {
        out[4 * i] = (uint8_t)(c->h[i] >> 24); out[4 * i + 1] = (uint8_t)(c->h[i] >> 16);
        out[4 * i + 2] = (uint8_t)(c->h[i] >> 8); out[4 * i + 3] = (uint8_t)c->h[i];
    }
}

void smsi_sha256(const uint8_t *data, size_t n, uint8_t out[32]) {
    smsi_sha256_ctx c;
    smsi_sha256_init(&c);
    smsi_sha256_update(&c, data, n);
    smsi_sha256_final(&c, out);
}

/* ---- HMAC-SHA256 (RFC 2104) ----------------------------------------------------------------------- */
void smsi_hmac_sha256(const uint8_t *key, size_t key_len, const uint8_t *data, size_t n, uint8_t out[32]) {
    uint8_t k[64] = {0}, pad[64], inner[32];
    smsi_sha256_ctx c;
    if (key_len > 64) smsi_sha256(key, key_len, k);
    else if (key_len) memcpy(k, key, key_len);
    for (int i = 0; i < 64; i++) pad[i] = (uint8_t)(k[i] ^ 0x36);
    smsi_sha256_init(&c);
    smsi_sha256_update(&c, pad, 64);
    smsi_sha256_update(&c, data, n);
    smsi_sha256_final(&c, inner);
    for (int i = 0; i < 64; i++) pad[i] = (uint8_t)(k[i] ^ 0x5c);
    smsi_sha256_init(&c);
    smsi_sha256_update(&c, pad, 64);
    smsi_sha256_update(&c, inner, 32);
    smsi_sha256_final(&c, out);
}

static int tags_equal(const uint8_t *a, const uint8_t *b) {     /* constant time */
    uint8_t d = 0;
    for (int i = 0; i < SMSI_TAG_SIZE; i++) d |= (uint8_t)(a[i] ^ b[i]);
    return d == 0;
}

/* ---- the codec ------------------------------------------------------------------------------------ */
static size_t payload_size(uint8_t type) {
    switch (type) {
    case SMSI_HELLO: return SMSI_HELLO_SIZE;
    case SMSI_WELCOME: return SMSI_WELCOME_SIZE;
    case SMSI_COMMAND: return SMSI_COMMAND_SIZE;
    case SMSI_REPORT: return SMSI_REPORT_SIZE;
    case SMSI_BYE: return SMSI_BYE_SIZE;
    default: return (size_t)-1;
    }
}

static void put_report(uint8_t *p, const smsi_report *r) {
    put64(p, r->ack_seq); put64(p + 8, r->ack_time_ns); put32(p + 16, r->dwell_ns);
    put32(p + 20, r->sample_age_ns); put64(p + 24, r->sample_time_ns); put32(p + 32, r->status);
    put32(p + 36, r->fault); put64(p + 40, r->fault_time_ns); putf64(p + 48, r->hub_angle);
    putf64(p + 56, r->hub_rate); putf64(p + 64, r->tip_deflection); putf64(p + 72, r->tip_arc);
    putf64(p + 80, r->applied_torque);
    for (int i = 0; i < SMSI_N_COUNTERS; i++) put32(p + 88 + 4 * i, r->counters[i]);
}

static int get_report(const uint8_t *p, smsi_report *r) {
    r->ack_seq = get64(p); r->ack_time_ns = get64(p + 8); r->dwell_ns = get32(p + 16);
    r->sample_age_ns = get32(p + 20); r->sample_time_ns = get64(p + 24); r->status = get32(p + 32);
    r->fault = get32(p + 36); r->fault_time_ns = get64(p + 40); r->hub_angle = getf64(p + 48);
    r->hub_rate = getf64(p + 56); r->tip_deflection = getf64(p + 64); r->tip_arc = getf64(p + 72);
    r->applied_torque = getf64(p + 80);
    for (int i = 0; i < SMSI_N_COUNTERS; i++) r->counters[i] = get32(p + 88 + 4 * i);
    return is_finite(r->hub_angle) && is_finite(r->hub_rate) && is_finite(r->tip_deflection) && is_finite(r->tip_arc)
           && is_finite(r->applied_torque);
}

smsi_result smsi_decode(const uint8_t *key, size_t key_len, const uint8_t *b, size_t n, smsi_datagram *d) {
    uint8_t tag[32];
    size_t length, end;
    memset(d, 0, sizeof *d);
    if (n < SMSI_HEADER_SIZE) return SMSI_DROP_TRUNCATED;
    if (memcmp(b, "SMSI", 4) != 0 || b[4] != SMSI_LINK_VERSION) return SMSI_DROP_MALFORMED;
    if (!(b[6] & SMSI_FLAG_SIGNED)) return SMSI_DROP_UNSIGNED;
    if ((b[6] & ~SMSI_FLAG_SIGNED) || b[7] || get16(b + 34)) return SMSI_DROP_MALFORMED;
    length = get16(b + 32);
    end = SMSI_HEADER_SIZE + length;
    if (n < end + SMSI_TAG_SIZE) return SMSI_DROP_TRUNCATED;
    if (n > end + SMSI_TAG_SIZE) return SMSI_DROP_MALFORMED;
    smsi_hmac_sha256(key, key_len, b, end, tag);
    if (!tags_equal(tag, b + end)) return SMSI_DROP_BAD_TAG;
    if (payload_size(b[5]) != length) return SMSI_DROP_MALFORMED;
    d->header.version = b[4]; d->header.type = b[5]; d->header.flags = b[6];
    d->header.session = get64(b + 8); d->header.sequence = get64(b + 16); d->header.time_ns = get64(b + 24);
    d->header.payload_length = (uint16_t)length;
    b += SMSI_HEADER_SIZE;
    switch (d->header.type) {
    case SMSI_HELLO:
        d->hello_flags = get32(b);
        if (get32(b + 4)) return SMSI_DROP_MALFORMED;
        break;
    case SMSI_COMMAND:
        d->echo_time_ns = get64(b); d->torque = getf64(b + 8); d->sim_time = getf64(b + 16); d->step = getf64(b + 24);
        if (!is_finite(d->torque) || !is_finite(d->sim_time) || !is_finite(d->step)) return SMSI_DROP_MALFORMED;
        break;
    case SMSI_REPORT:
        if (!get_report(b, &d->report)) return SMSI_DROP_MALFORMED;
        break;
    case SMSI_WELCOME:
        d->hello_nonce = get64(b); d->tick_ns = get32(b + 8); d->watchdog_us = get32(b + 12);
        if (!get_report(b + 16, &d->report)) return SMSI_DROP_MALFORMED;
        break;
    default:   /* BYE */
        break;
    }
    return SMSI_OK;
}

size_t smsi_encode(const uint8_t *key, size_t key_len, const smsi_datagram *d, uint8_t *b, size_t cap) {
    size_t length = payload_size(d->header.type), total;
    uint8_t *p = b + SMSI_HEADER_SIZE;
    if (length == (size_t)-1) return 0;
    total = SMSI_HEADER_SIZE + length + SMSI_TAG_SIZE;
    if (cap < total) return 0;
    memcpy(b, "SMSI", 4);
    b[4] = SMSI_LINK_VERSION; b[5] = d->header.type; b[6] = SMSI_FLAG_SIGNED; b[7] = 0;
    put64(b + 8, d->header.session); put64(b + 16, d->header.sequence); put64(b + 24, d->header.time_ns);
    put16(b + 32, (uint16_t)length); put16(b + 34, 0);
    switch (d->header.type) {
    case SMSI_HELLO: put32(p, d->hello_flags); put32(p + 4, 0); break;
    case SMSI_COMMAND:
        put64(p, d->echo_time_ns); putf64(p + 8, d->torque); putf64(p + 16, d->sim_time); putf64(p + 24, d->step);
        break;
    case SMSI_REPORT: put_report(p, &d->report); break;
    case SMSI_WELCOME:
        put64(p, d->hello_nonce); put32(p + 8, d->tick_ns); put32(p + 12, d->watchdog_us);
        put_report(p + 16, &d->report);
        break;
    default: break;
    }
    smsi_hmac_sha256(key, key_len, b, SMSI_HEADER_SIZE + length, b + SMSI_HEADER_SIZE + length);
    return total;
}

/* ---- the sequence window -------------------------------------------------------------------------- */
void smsi_window_init(smsi_window *w, uint64_t newest) { w->newest = newest; w->seen = 1; }

smsi_result smsi_window_verdict(const smsi_window *w, uint64_t seq) {
    uint64_t d;
    if (seq > w->newest) return SMSI_OK;
    d = w->newest - seq;
    if (d >= SMSI_WINDOW) return SMSI_DROP_REPLAYED;
    return (w->seen >> d) & 1u ? SMSI_DROP_DUPLICATE : SMSI_DROP_OUT_OF_ORDER;
}

uint64_t smsi_window_accept(smsi_window *w, uint64_t seq) {
    if (seq > w->newest) {
        uint64_t shift = seq - w->newest;
        w->seen = shift < SMSI_WINDOW ? (w->seen << shift) | 1u : 1u;
        w->newest = seq;
        return shift - 1;
    }
    w->seen |= (uint64_t)1 << (w->newest - seq);
    return 0;
}

/* ---- the rig's link ------------------------------------------------------------------------------- */
void smsi_rig_link_init(smsi_rig_link *l, const uint8_t *key, size_t key_len, uint32_t tick_ns,
                        uint64_t watchdog_ns, uint64_t (*random_u64)(void *), void *rng_ctx) {
    memset(l, 0, sizeof *l);
    if (key_len > 64) {
        smsi_sha256(key, key_len, l->key);
        l->key_len = 32;
    } else {
        if (key_len) memcpy(l->key, key, key_len);
        l->key_len = key_len;
    }
    l->tick_ns = tick_ns;
    l->watchdog_ns = watchdog_ns;
    l->random_u64 = random_u64;
    l->rng_ctx = rng_ctx;
    l->state = SMSI_IDLE;
}

static int drop(smsi_rig_link *l, smsi_result reason) {
    l->counters[SMSI_C_LOST + (int)reason]++;
    l->last_drop = reason;
    return SMSI_ACT_DROPPED;
}

static void answer(smsi_rig_link *l, const smsi_header *h, uint64_t now, int kind) {
    l->ack_seq = h->sequence; l->ack_time_ns = h->time_ns; l->ack_received_ns = now; l->reply_kind = kind;
}

static int seen_hello(const smsi_rig_link *l, uint64_t nonce) {
    for (unsigned i = 0; i < l->n_hellos; i++)
        if (l->hellos[i] == nonce) return 1;
    return 0;
}

static int hello(smsi_rig_link *l, const smsi_datagram *d, uint64_t now) {
    const smsi_header *h = &d->header;
    uint64_t nonce = h->session, id;
    if (l->state == SMSI_PENDING && nonce == l->hello_nonce) {      /* a retransmission of the pending one */
        smsi_result v = smsi_window_verdict(&l->window, h->sequence);
        if (v != SMSI_OK) return drop(l, v);
        smsi_window_accept(&l->window, h->sequence);
        answer(l, h, now, 1);
        return SMSI_ACT_RETRY;
    }
    if (seen_hello(l, nonce)) return drop(l, SMSI_DROP_REPLAYED);
    l->hellos[l->next_hello] = nonce;
    l->next_hello = (l->next_hello + 1) % SMSI_HELLO_MEMORY;
    if (l->n_hellos < SMSI_HELLO_MEMORY) l->n_hellos++;
    if (l->state == SMSI_ACTIVE && l->fault == SMSI_FAULT_NONE && now - l->last_applied_ns <= l->watchdog_ns) {
        l->busy_nonce = nonce; l->busy_seq = h->sequence; l->busy_time_ns = h->time_ns; l->busy_received_ns = now;
        l->reply_kind = 2;
        return SMSI_ACT_BUSY;
    }
    answer(l, h, now, 1);
    if ((d->hello_flags & SMSI_HELLO_RESET_FAULT) && !(l->sample.status & SMSI_STATUS_LIMIT)) {
        l->fault = SMSI_FAULT_NONE;
        l->fault_time_ns = 0;
    }
    do id = l->random_u64(l->rng_ctx); while (id == 0);
    l->state = SMSI_PENDING;
    l->session = id;
    l->session_start_ns = now;
    l->hello_nonce = nonce;
    smsi_window_init(&l->window, h->sequence);
    l->command_torque = 0.0;
    l->command_seq = 0;
    return SMSI_ACT_SESSION;
}

int smsi_rig_link_receive(smsi_rig_link *l, const uint8_t *buf, size_t n, uint64_t now) {
    smsi_datagram d;
    smsi_result r;
    l->counters[SMSI_C_RECEIVED]++;
    r = smsi_decode(l->key, l->key_len, buf, n, &d);
    if (r != SMSI_OK) return drop(l, r);
    if (d.header.type != SMSI_HELLO && d.header.type != SMSI_COMMAND && d.header.type != SMSI_BYE)
        return drop(l, SMSI_DROP_MALFORMED);
    if (d.header.type == SMSI_HELLO) return hello(l, &d, now);
    if ((l->state != SMSI_PENDING && l->state != SMSI_ACTIVE) || d.header.session != l->session)
        return drop(l, SMSI_DROP_WRONG_SESSION);
    r = smsi_window_verdict(&l->window, d.header.sequence);
    if (r != SMSI_OK) return drop(l, r);
    if (d.header.type == SMSI_COMMAND) {
        if (d.echo_time_ns > now || d.echo_time_ns < l->session_start_ns) return drop(l, SMSI_DROP_MALFORMED);
        if (now - d.echo_time_ns > l->watchdog_ns) return drop(l, SMSI_DROP_LATE);
    }
    l->counters[SMSI_C_LOST] += (uint32_t)smsi_window_accept(&l->window, d.header.sequence);
    answer(l, &d.header, now, 0);
    if (d.header.type == SMSI_BYE) {
        l->state = SMSI_CLOSED;
        l->command_torque = 0.0;
        l->command_seq = 0;
        return SMSI_ACT_BYE;
    }
    l->state = SMSI_ACTIVE;
    l->command_torque = d.torque;
    l->command_seq = d.header.sequence;
    l->last_applied_ns = now;
    return SMSI_ACT_COMMAND;
}

int smsi_rig_link_poll(smsi_rig_link *l, uint64_t now) {
    if (l->state == SMSI_ACTIVE && l->fault == SMSI_FAULT_NONE && now - l->last_applied_ns > l->watchdog_ns) {
        smsi_rig_link_latch(l, SMSI_FAULT_WATCHDOG, now);
        return 1;
    }
    return 0;
}

void smsi_rig_link_latch(smsi_rig_link *l, uint32_t code, uint64_t now) {
    if (l->fault == SMSI_FAULT_NONE) {
        l->fault = code;
        l->fault_time_ns = now;
    }
}

double smsi_rig_link_torque(const smsi_rig_link *l) {
    return l->state == SMSI_ACTIVE && l->fault == SMSI_FAULT_NONE ? l->command_torque : 0.0;
}

void smsi_rig_link_set_sample(smsi_rig_link *l, const smsi_sample *s) {
    l->sample = *s;
    l->sample.status &= SMSI_STATUS_LIMIT | SMSI_STATUS_SATURATED;
}

static void fill_report(const smsi_rig_link *l, uint64_t now, uint64_t seq, uint64_t ack_time, uint64_t received,
                        smsi_report *r) {
    uint32_t status = l->sample.status;
    if (l->state == SMSI_ACTIVE) status |= SMSI_STATUS_ACTIVE;
    if (l->state == SMSI_CLOSED) status |= SMSI_STATUS_CLOSED;
    if (l->fault) status |= SMSI_STATUS_FAULT;
    r->ack_seq = seq;
    r->ack_time_ns = ack_time;
    r->dwell_ns = seq && now > received ? (now - received > 0xFFFFFFFFu ? 0xFFFFFFFFu : (uint32_t)(now - received)) : 0;
    r->sample_age_ns = now > l->sample.taken_ns ?
        (now - l->sample.taken_ns > 0xFFFFFFFFu ? 0xFFFFFFFFu : (uint32_t)(now - l->sample.taken_ns)) : 0;
    r->sample_time_ns = l->sample.time_ns;
    r->status = status;
    r->fault = l->fault;
    r->fault_time_ns = l->fault_time_ns;
    r->hub_angle = l->sample.hub_angle; r->hub_rate = l->sample.hub_rate;
    r->tip_deflection = l->sample.tip_deflection; r->tip_arc = l->sample.tip_arc;
    r->applied_torque = l->sample.applied_torque;
}

static size_t emit(smsi_rig_link *l, smsi_datagram *d, uint64_t now, uint8_t *buf, size_t cap) {
    size_t n;
    l->sequence++;
    l->counters[SMSI_C_SENT]++;
    d->header.sequence = l->sequence;
    d->header.time_ns = now;
    /* the counters as they will be once this datagram is sent */
    memcpy(d->report.counters, l->counters, sizeof l->counters);
    n = smsi_encode(l->key, l->key_len, d, buf, cap);
    if (!n) {
        l->sequence--;
        l->counters[SMSI_C_SENT]--;
    }
    return n;
}

size_t smsi_rig_link_report(smsi_rig_link *l, uint64_t now, uint8_t *buf, size_t cap) {
    smsi_datagram d;
    memset(&d, 0, sizeof d);
    d.header.type = SMSI_REPORT;
    d.header.session = l->session;
    fill_report(l, now, l->ack_seq, l->ack_time_ns, l->ack_received_ns, &d.report);
    return emit(l, &d, now, buf, cap);
}

size_t smsi_rig_link_reply(smsi_rig_link *l, uint64_t now, uint8_t *buf, size_t cap) {
    smsi_datagram d;
    int busy = l->reply_kind == 2;
    if (l->reply_kind == 0) return smsi_rig_link_report(l, now, buf, cap);
    memset(&d, 0, sizeof d);
    d.header.type = SMSI_WELCOME;
    d.header.session = busy ? 0 : l->session;
    d.hello_nonce = busy ? l->busy_nonce : l->hello_nonce;
    d.tick_ns = l->tick_ns;
    d.watchdog_us = (uint32_t)(l->watchdog_ns / 1000u);
    if (busy) {
        fill_report(l, now, l->busy_seq, l->busy_time_ns, l->busy_received_ns, &d.report);
        d.report.status = (d.report.status & ~SMSI_STATUS_ACTIVE) | SMSI_STATUS_BUSY;
    } else {
        fill_report(l, now, l->ack_seq, l->ack_time_ns, l->ack_received_ns, &d.report);
    }
    return emit(l, &d, now, buf, cap);
}
