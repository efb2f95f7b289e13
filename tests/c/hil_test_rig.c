/* A minimal rig on the C pair, for tests/test_hil_c.py: UDP on 127.0.0.1, 1 kHz ticks on
 * CLOCK_MONOTONIC, the paper's rigid model eq. (20) theta'' = -0.0599 theta' + 0.0528 u stepped by its
 * exact zero-order hold, ideal sensors, the pair's watchdog (50 ms).
 *
 *     hil_test_rig PORT KEY DURATION_S      (PORT 0: any; prints "listening on 127.0.0.1:PORT")
 *
 * What a firmware's main loop would do, on POSIX instead of a microcontroller. */
#define _POSIX_C_SOURCE 200809L
#include "smsi_rig_link.h"

#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

static uint64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

static uint64_t urandom_u64(void *ctx) {
    uint64_t v = 0;
    FILE *f = fopen("/dev/urandom", "rb");
    (void)ctx;
    if (f) {
        if (fread(&v, sizeof v, 1, f) != 1) v = now_ns();
        fclose(f);
    }
    return v;
}

int main(int argc, char **argv) {
    const double a = 0.0599, b = 0.0528, dt = 0.001, length = 0.5;
    const uint64_t tick = 1000000u;
    double theta = 0.0, omega = 0.0, applied = 0.0;
    double e, g;
    smsi_rig_link link;
    struct sockaddr_in addr, peer, from;
    socklen_t len = sizeof addr;
    int have_peer = 0, sock;
    uint64_t origin, ticks = 0, end;
    uint8_t buf[SMSI_MAX_DATAGRAM], out[SMSI_MAX_DATAGRAM];
    if (argc != 4) {
        fprintf(stderr, "usage: hil_test_rig PORT KEY DURATION_S\n");
        return 2;
    }
    e = exp(-a * dt);
    g = (1.0 - e) / a;                          /* integral of exp(-a s) over [0, dt] */
    smsi_rig_link_init(&link, (const uint8_t *)argv[2], strlen(argv[2]), (uint32_t)tick, 50000000u,
                       urandom_u64, NULL);
    sock = socket(AF_INET, SOCK_DGRAM, 0);
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_port = htons((uint16_t)atoi(argv[1]));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (sock < 0 || bind(sock, (struct sockaddr *)&addr, sizeof addr) != 0 ||
        getsockname(sock, (struct sockaddr *)&addr, &len) != 0) {
        perror("hil_test_rig: bind");
        return 1;
    }
    printf("listening on 127.0.0.1:%u\n", ntohs(addr.sin_port));
    fflush(stdout);
    origin = now_ns();
    end = origin + (uint64_t)(atof(argv[3]) * 1e9);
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
                    if (action != SMSI_ACT_DROPPED) {
                        size_t m = smsi_rig_link_reply(&link, now_ns(), out, sizeof out);
                        if (action != SMSI_ACT_BUSY) { peer = from; have_peer = 1; }
                        sendto(sock, out, m, 0, (struct sockaddr *)&from, fl);
                    }
                }
            }
            continue;
        }
        while (now_ns() >= origin + (ticks + 1) * tick) {       /* one tick (caught up if late) */
            double u;
            t = now_ns();
            if (smsi_rig_link_poll(&link, t) && have_peer) {
                size_t m = smsi_rig_link_report(&link, t, out, sizeof out);
                sendto(sock, out, m, 0, (struct sockaddr *)&peer, sizeof peer);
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
