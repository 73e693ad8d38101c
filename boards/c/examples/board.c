/* An example board: the saa-hil HIL protocol over a serial line (a pty on
 * the host) with the library, flying hold.c's attitude/altitude hold. It is
 * written the way it would run on a microcontroller: a receive "interrupt"
 * (here: what read() returns) fills a ring buffer, the main loop drains it
 * through the decoder into the session, and polls the session with a
 * microsecond clock. Only main() and the three port functions are POSIX.
 *
 *   saa-board-c --pty            prints "pty /dev/pts/N"; then saa-sim run S --fc serial:/dev/pts/N
 *   saa-board-c --pty --slcan    the same as a USB-CAN adapter: saa-sim run S --fc slcan:/dev/pts/N
 *   saa-board-c --serial PATH    a serial device
 *   saa-board-c --can IFACE [--fd]   SocketCAN (Linux): saa-sim run S --fc can:IFACE (canfd:IFACE) */
#define _XOPEN_SOURCE 600
#define _DEFAULT_SOURCE /* cfmakeraw, B921600 */
#include "hold.h"
#include "saa_hil/can.h"
#include "saa_hil/serial.h"
#include "saa_hil/session.h"
#include "saa_hil/slcan.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>
#ifdef __linux__
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#endif

/* ---- the port: a file descriptor, a clock ---- */
static int port_fd = -1;

static uint64_t micros(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint64_t)t.tv_sec * 1000000u + (uint64_t)t.tv_nsec / 1000u;
}

static void port_write(const uint8_t *b, size_t n) {
    while (n > 0) {
        ssize_t w = write(port_fd, b, n);
        if (w < 0) {
            if (errno == EINTR || errno == EAGAIN) continue;
            return;
        }
        b += w;
        n -= (size_t)w;
    }
}

/* ---- the receive ring, as an interrupt handler would fill it ---- */
#define RING 4096u
static uint8_t ring[RING];
static volatile uint32_t ring_head, ring_tail; /* head: written by the "ISR"; tail: by the main loop */
static uint32_t ring_dropped;

static void rx_isr(const uint8_t *b, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) {
        uint32_t next = (ring_head + 1u) % RING;
        if (next == ring_tail) {
            ring_dropped++;
            continue;
        }
        ring[ring_head] = b[i];
        ring_head = next;
    }
}

static int ring_pop(uint8_t *b) {
    if (ring_tail == ring_head) return 0;
    *b = ring[ring_tail];
    ring_tail = (ring_tail + 1u) % RING;
    return 1;
}

/* ---- media ---- */
static int use_slcan, use_socketcan, use_fd;
static saa_can_sender can_tx;

#ifdef __linux__
/* One frame out on SocketCAN (extended id; FD frames as canfd_frame). */
static void socketcan_write(const saa_can_frame *f) {
    struct canfd_frame c;
    memset(&c, 0, sizeof(c));
    c.can_id = f->id | CAN_EFF_FLAG;
    c.len = f->len;
    memcpy(c.data, f->data, f->len);
    port_write((const uint8_t *)&c, use_fd ? CANFD_MTU : CAN_MTU);
}

static int open_socketcan(const char *iface) {
    struct sockaddr_can addr;
    struct ifreq ifr;
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW), on = 1;
    if (fd < 0) return -1;
    if (use_fd && setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof(on)) < 0) return -1;
    memset(&ifr, 0, sizeof(ifr));
    strncpy(ifr.ifr_name, iface, IFNAMSIZ - 1);
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0) return -1;
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof(addr)) < 0) return -1;
    return fd;
}
#endif

static void send_packet(void *ctx, const saa_packet *p) {
    uint8_t bytes[SAA_MAX_PACKET_LEN], frame[SAA_MAX_FRAME_LEN];
    int n = saa_encode(p, bytes, sizeof(bytes));
    (void)ctx;
    if (n < 0) return;
    if (use_socketcan) {
#ifdef __linux__
        saa_can_frame frames[16];
        int count = saa_can_fragment(&can_tx, bytes, (size_t)n, frames, 16), i;
        for (i = 0; i < count; i++) socketcan_write(&frames[i]);
#endif
    } else if (use_slcan) {
        saa_can_frame frames[16];
        int count = saa_can_fragment(&can_tx, bytes, (size_t)n, frames, 16), i;
        for (i = 0; i < count; i++) {
            char line[SAA_SLCAN_MAX_LINE + 1];
            int len = saa_slcan_encode(&frames[i], line, sizeof(line));
            if (len > 0) port_write((const uint8_t *)line, (size_t)len);
        }
    } else {
        int len = saa_serial_frame(bytes, (size_t)n, frame, sizeof(frame));
        if (len > 0) port_write(frame, (size_t)len);
    }
}

static int open_pty(void) {
    int fd = posix_openpt(O_RDWR | O_NOCTTY);
    struct termios t;
    if (fd < 0 || grantpt(fd) || unlockpt(fd)) return -1;
    if (tcgetattr(fd, &t) == 0) {
        cfmakeraw(&t);
        tcsetattr(fd, TCSANOW, &t);
    }
    printf("pty %s\n", ptsname(fd));
    fflush(stdout);
    return fd;
}

static int open_serial(const char *path) {
    int fd = open(path, O_RDWR | O_NOCTTY);
    struct termios t;
    if (fd < 0) return -1;
    if (tcgetattr(fd, &t) == 0) {
        cfmakeraw(&t);
        cfsetispeed(&t, B921600);
        cfsetospeed(&t, B921600);
        tcsetattr(fd, TCSANOW, &t);
    }
    return fd;
}

int main(int argc, char **argv) {
    static hold_state hold;
    static saa_session session;
    saa_serial_decoder serial_rx;
    saa_slcan_decoder slcan_rx;
    saa_can_receiver can_rx;
    const char *serial_path = NULL, *can_iface = NULL;
    int pty = 0, i, engaged_once = 0;
    for (i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--pty")) pty = 1;
        else if (!strcmp(argv[i], "--slcan")) use_slcan = 1;
        else if (!strcmp(argv[i], "--serial") && i + 1 < argc) serial_path = argv[++i];
        else if (!strcmp(argv[i], "--can") && i + 1 < argc) can_iface = argv[++i];
        else if (!strcmp(argv[i], "--fd")) use_fd = 1;
        else {
            fprintf(stderr, "usage: %s --pty | --serial PATH [--slcan] | --can IFACE [--fd]\n", argv[0]);
            return 2;
        }
    }
#ifdef __linux__
    if (can_iface) {
        use_socketcan = 1;
        port_fd = open_socketcan(can_iface);
    } else
#endif
        port_fd = pty ? open_pty() : serial_path ? open_serial(serial_path) : -1;
    if (port_fd < 0) {
        fprintf(stderr, "saa-board-c: no port (%s)\n", strerror(errno));
        return 1;
    }
    hold_init(&hold);
    saa_serial_init(&serial_rx);
    saa_slcan_init(&slcan_rx);
    saa_can_receiver_init(&can_rx, use_fd ? SAA_CAN_FD : SAA_CAN_CLASSIC);
    saa_can_sender_init(&can_tx, use_fd ? SAA_CAN_FD : SAA_CAN_CLASSIC, SAA_NODE_FLIGHT_CONTROLLER);
    saa_session_init(&session, 0xC0DE, hold_step, send_packet, &hold, 5000000u);
    if (!use_slcan && !use_socketcan) port_write((const uint8_t *)"", 1); /* a stream starts with one 0x00 */
    for (;;) {
        struct pollfd pfd = {port_fd, POLLIN, 0};
        uint8_t buf[512], b;
        saa_packet p;
        saa_can_frame f;
        int r = poll(&pfd, 1, 1);
        if (r > 0 && (pfd.revents & POLLIN) && use_socketcan) {
#ifdef __linux__
            /* A CAN controller's receive interrupt hands over whole frames. */
            struct canfd_frame c;
            ssize_t n = read(port_fd, &c, sizeof(c));
            if (n == CAN_MTU || n == CANFD_MTU) {
                f.id = c.can_id & CAN_EFF_MASK;
                f.len = c.len;
                memcpy(f.data, c.data, c.len > 64 ? 64 : c.len);
                if ((c.can_id & CAN_EFF_FLAG) && saa_can_push(&can_rx, &f, &p)) saa_session_packet(&session, &p, micros());
            }
#endif
        } else if (r > 0 && (pfd.revents & POLLIN)) {
            ssize_t n = read(port_fd, buf, sizeof(buf));
            if (n > 0) rx_isr(buf, (size_t)n);
        } else if (r > 0 && (pfd.revents & (POLLHUP | POLLERR)) && engaged_once) {
            break; /* the simulator closed the line */
        }
        while (ring_pop(&b)) {
            uint64_t now = micros();
            if (use_slcan) {
                int got = saa_slcan_push(&slcan_rx, b, &f);
                if (got == 2) port_write((const uint8_t *)"\r", 1);
                if (got == 1 && saa_can_push(&can_rx, &f, &p)) saa_session_packet(&session, &p, now);
            } else if (saa_serial_push(&serial_rx, b, &p)) {
                saa_session_packet(&session, &p, now);
            }
        }
        session.rx_bad = use_socketcan ? can_rx.transfers_bad
                         : use_slcan   ? can_rx.transfers_bad + slcan_rx.lines_bad
                                       : serial_rx.frames_bad;
        saa_session_poll(&session, micros());
        if (session.state == SAA_SESSION_ENGAGED) engaged_once = 1;
        if (session.state == SAA_SESSION_ENDED || (engaged_once && session.state == SAA_SESSION_LOST)) break;
    }
    fprintf(stderr, "saa-board-c: %s, %u steps, %u repeated syncs, %u sensor packets, %u bad frames, %u bytes dropped\n",
            session.state == SAA_SESSION_ENDED ? "session ended" : "simulator lost", (unsigned)session.steps,
            (unsigned)session.repeated_syncs, (unsigned)session.sensor_packets, (unsigned)session.rx_bad,
            (unsigned)ring_dropped);
    return session.state == SAA_SESSION_ENDED ? 0 : 1;
}
