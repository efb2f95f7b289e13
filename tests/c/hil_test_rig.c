/* A minimal rig on the C pair, for tests/test_hil_c.py: UDP on 127.0.0.1, 1 kHz ticks on
 * CLOCK_MONOTONIC, the paper's rigid model eq. (20) theta'' = -0.0599 theta' + 0.0528 u stepped by its
 * exact zero-order hold, ideal sensors, the pair's watchdog (50 ms) and max age (5 ms).
 *
 *     hil_test_rig [--key-file PATH | --insecure-no-key] [--latch-file PATH] [--max-age-ms MS] PORT DURATION_S
 *
 * PORT 0: any; prints "listening on 127.0.0.1:PORT". The key is never on the command line: the file
 * PATH (refused if group or others may access it, or shorter than 16 bytes; one trailing newline
 * dropped), else the environment variable SMSI_RIG_KEY. The latch file keeps a latched fault across
 * restarts (one decimal fault code). The rig's nonces come from getrandom() or /dev/urandom; if
 * neither works the HELLO is not answered and the rig says so (never a clock instead).
 *
 * What a firmware's main loop would do, on POSIX instead of a microcontroller. */
#define _GNU_SOURCE
#include "smsi_rig_link.h"

#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

static uint64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

/* n bytes from the OS: getrandom(), else /dev/urandom; -1 if neither gives them (never a clock) */
static int os_random(void *ctx, uint8_t *out, size_t n) {
    size_t got = 0;
    FILE *f;
    (void)ctx;
    while (got < n) {
        ssize_t r = getrandom(out + got, n - got, 0);
        if (r < 0) {
            if (errno == EINTR) continue;
            break;
        }
        got += (size_t)r;
    }
    if (got == n) return 0;
    f = fopen("/dev/urandom", "rb");
    if (!f) return -1;
    got = fread(out, 1, n, f);
    fclose(f);
    return got == n ? 0 : -1;
}

/* the key file's bytes into key (one trailing newline dropped); its length, or 0 with a message */
static size_t read_key_file(const char *path, uint8_t *key, size_t cap) {
    struct stat st;
    size_t n;
    FILE *f = fopen(path, "rb");
    if (!f || fstat(fileno(f), &st) != 0) {
        fprintf(stderr, "hil_test_rig: key file %s: cannot read it (%s)\n", path, strerror(errno));
        if (f) fclose(f);
        return 0;
    }
    if (st.st_mode & (S_IRWXG | S_IRWXO)) {
        fprintf(stderr, "hil_test_rig: key file %s: group or others may access it (mode %04o): chmod 600 %s\n",
                path, (unsigned)(st.st_mode & 07777), path);
        fclose(f);
        return 0;
    }
    n = fread(key, 1, cap, f);
    fclose(f);
    if (n && key[n - 1] == '\n') n--;
    if (n && key[n - 1] == '\r') n--;
    return n;
}

static uint32_t read_latch(const char *path) {
    unsigned code = 0;
    FILE *f = path ? fopen(path, "r") : NULL;
    if (!f) return SMSI_FAULT_NONE;
    if (fscanf(f, "%u", &code) != 1) code = SMSI_FAULT_WATCHDOG;     /* unreadable: stay safe */
    fclose(f);
    return (uint32_t)code;
}

static void write_latch(const char *path, uint32_t code) {       /* atomically: a crash leaves old or new */
    char tmp[4096];
    FILE *f;
    if (!path) return;
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    f = fopen(tmp, "w");
    if (!f) return;
    fprintf(f, "%u\n", (unsigned)code);
    fflush(f);
    fsync(fileno(f));
    fclose(f);
    rename(tmp, path);
}

int main(int argc, char **argv) {
    const double a = 0.0599, b = 0.0528, dt = 0.001, length = 0.5;
    const uint64_t tick = 1000000u;
    double theta = 0.0, omega = 0.0, applied = 0.0;
    double e, g;
    smsi_rig_link link;
    struct sockaddr_in addr, peer, from;
    socklen_t len = sizeof addr;
    int have_peer = 0, sock, insecure = 0, arg = 1;
    uint64_t origin, ticks = 0, end;
    uint8_t buf[SMSI_MAX_DATAGRAM], out[SMSI_MAX_DATAGRAM], key[SMSI_MAX_KEY_BYTES];
    size_t key_len = 0;
    const char *key_file = NULL, *latch_file = NULL, *env;
    uint32_t saved;
    double max_age_ms = 5.0;
    for (; arg < argc && strncmp(argv[arg], "--", 2) == 0; arg++) {
        if (strcmp(argv[arg], "--insecure-no-key") == 0) insecure = 1;
        else if (strcmp(argv[arg], "--key-file") == 0 && arg + 1 < argc) key_file = argv[++arg];
        else if (strcmp(argv[arg], "--latch-file") == 0 && arg + 1 < argc) latch_file = argv[++arg];
        else if (strcmp(argv[arg], "--max-age-ms") == 0 && arg + 1 < argc) max_age_ms = atof(argv[++arg]);
        else break;
    }
    if (argc - arg != 2) {
        fprintf(stderr, "usage: hil_test_rig [--key-file PATH | --insecure-no-key] [--latch-file PATH] "
                        "[--max-age-ms MS] PORT DURATION_S\n");
        return 2;
    }
    if (key_file) {
        key_len = read_key_file(key_file, key, sizeof key);
        if (!key_len) return 2;
    } else if (!insecure && (env = getenv("SMSI_RIG_KEY")) != NULL) {
        key_len = strlen(env) < sizeof key ? strlen(env) : sizeof key;
        memcpy(key, env, key_len);
    }
    if (insecure && key_len) {
        fprintf(stderr, "hil_test_rig: --insecure-no-key and a key: use one or the other\n");
        return 2;
    }
    if (!insecure && key_len < SMSI_MIN_KEY_BYTES) {
        fprintf(stderr, "hil_test_rig: %s: a key needs at least %d bytes (--key-file PATH or SMSI_RIG_KEY)\n",
                key_len ? "the key is too short" : "no key", SMSI_MIN_KEY_BYTES);
        return 2;
    }
    if (insecure) fprintf(stderr, "hil_test_rig: warning: --insecure-no-key: the link is UNAUTHENTICATED\n");
    e = exp(-a * dt);
    g = (1.0 - e) / a;                          /* integral of exp(-a s) over [0, dt] */
    saved = read_latch(latch_file);
    if (!(max_age_ms > 0.0 && max_age_ms < 50.0) ||
        smsi_rig_link_init(&link, key, key_len, (uint32_t)tick, 50000000u, (uint64_t)(max_age_ms * 1e6), os_random,
                           NULL, saved) != 0) {
        fprintf(stderr, "hil_test_rig: the link refused its configuration\n");
        return 2;
    }
    sock = socket(AF_INET, SOCK_DGRAM, 0);
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_port = htons((uint16_t)atoi(argv[arg]));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (sock < 0 || bind(sock, (struct sockaddr *)&addr, sizeof addr) != 0 ||
        getsockname(sock, (struct sockaddr *)&addr, &len) != 0) {
        perror("hil_test_rig: bind");
        return 1;
    }
    printf("listening on 127.0.0.1:%u\n", ntohs(addr.sin_port));
    fflush(stdout);
    origin = now_ns();
    end = origin + (uint64_t)(atof(argv[arg + 1]) * 1e9);
    for (;;) {
        uint64_t deadline = origin + (ticks + 1) * tick, t = now_ns();
        if (t >= end) break;
        if (t < deadline) {
            fd_set fds;
            struct timeval tv = {0, (long)((deadline - t) / 1000u)};
            FD_ZERO(&fds);
            FD_SET(sock, &fds);
            if (select(sock + 1, &fds, NULL, NULL, &tv) > 0) {
                socklen_t fl = sizeof from;
                ssize_t n = recvfrom(sock, buf, sizeof buf, 0, (struct sockaddr *)&from, &fl);
                if (n > 0) {
                    int action = smsi_rig_link_receive(&link, buf, (size_t)n, now_ns());
                    if (action == SMSI_ACT_SESSION) {         /* home: at rest at 0, rig time 0 */
                        theta = omega = applied = 0.0;
                        origin = now_ns();
                        ticks = 0;
                        smsi_sample s = {0, origin, 0.0, 0.0, 0.0, 0.0, 0.0, 0};
                        smsi_rig_link_set_sample(&link, &s);
                    }
                    if (action == SMSI_ACT_NO_RANDOM)
                        fprintf(stderr, "hil_test_rig: no random bytes from the OS: HELLO not answered\n");
                    else if (action != SMSI_ACT_DROPPED) {
                        size_t m = smsi_rig_link_reply(&link, now_ns(), out, sizeof out);
                        if (action != SMSI_ACT_BUSY && action != SMSI_ACT_WELCOME && action != SMSI_ACT_LATE) {
                            peer = from;
                            have_peer = 1;
                        }
                        sendto(sock, out, m, 0, (struct sockaddr *)&from, fl);
                    }
                    if (link.fault != saved) write_latch(latch_file, saved = link.fault);   /* a reset clears it */
                }
            }
            continue;
        }
        while (now_ns() >= origin + (ticks + 1) * tick) {       /* one tick (caught up if late) */
            double u;
            t = now_ns();
            if (smsi_rig_link_poll(&link, t)) {
                write_latch(latch_file, saved = link.fault);
                if (have_peer) {
                    size_t m = smsi_rig_link_report(&link, t, out, sizeof out);
                    if (m) sendto(sock, out, m, 0, (struct sockaddr *)&peer, sizeof peer);
                }
            }
            u = smsi_rig_link_torque(&link);
            applied = u;
            theta += omega * g + b * u * (dt - g) / a;
            omega = omega * e + b * u * g;
            ticks++;
            {
                smsi_sample s = {ticks * tick, t, theta, omega, 0.0, length * theta, applied, 0};
                smsi_rig_link_set_sample(&link, &s);
            }
        }
    }
    printf("stopped: sent %u received %u lost %u dropped %u\n", link.counters[0], link.counters[1],
           link.counters[2], link.counters[3] + link.counters[4] + link.counters[5] + link.counters[6] +
           link.counters[7] + link.counters[8] + link.counters[9] + link.counters[10] + link.counters[11]);
    close(sock);
    return 0;
}
