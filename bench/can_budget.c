/* SPDX-License-Identifier: MIT */
/* can_budget.c - CAN bus budget of one rt_ctrl control cycle, computed from the
 * frames the backend really sends (built with the same codec, rt_ctrl/hw/can/bus/wam_can.c):
 * frames and bits per cycle, bus load at 500 Hz and 1 kHz on a 1 Mbit/s bus,
 * and the highest cycle rate the protocol allows with zero host time.
 *
 * Bits per frame (CAN 2.0A, 11-bit id, N data bytes): SOF + id 11 + RTR + IDE + r0
 * + DLC 4 + 8N + CRC 15 are stuffable (34 + 8N bits), then CRC delimiter, ACK slot,
 * ACK delimiter, EOF 7 and the 3-bit intermission: 47 + 8N bits unstuffed.
 * Worst-case stuffing adds floor((34 + 8N - 1) / 4) bits. "exact" stuffs the real
 * bit stream of the example frame (CRC-15 computed), so it depends on the payload.
 *
 * Build and run (also `make bench` through bench/run.sh when wired there):
 *   cc -std=c11 -D_GNU_SOURCE -O2 -Irt_ctrl -Isim bench/can_budget.c rt_ctrl/hw/can/bus/wam_can.c \
 *      -lm -o build/can_budget && build/can_budget [--json] [--poll-hz 50]
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hw/can/bus/wam_can.h"

#define BITRATE 1e6   /* bit/s */

static int nominal_bits(int n) { return 47 + 8 * n; }
static int worst_bits(int n) { return nominal_bits(n) + (34 + 8 * n - 1) / 4; }

/* Exact length with bit stuffing of this frame's real bit stream. */
static int exact_bits(const struct can_frame *f)
{
    int bits[128], nb = 0;
    bits[nb++] = 0;                                          /* SOF */
    for (int i = 10; i >= 0; i--) bits[nb++] = (int)((f->can_id >> i) & 1u);
    bits[nb++] = 0; bits[nb++] = 0; bits[nb++] = 0;          /* RTR, IDE, r0 */
    for (int i = 3; i >= 0; i--) bits[nb++] = (f->len >> i) & 1;
    for (int k = 0; k < f->len; k++)
        for (int i = 7; i >= 0; i--) bits[nb++] = (f->data[k] >> i) & 1;
    unsigned crc = 0;                                        /* CRC-15, poly 0x4599 */
    for (int i = 0; i < nb; i++) {
        unsigned nxt = (unsigned)bits[i] ^ ((crc >> 14) & 1u);
        crc = (crc << 1) & 0x7FFFu;
        if (nxt) crc ^= 0x4599u;
    }
    for (int i = 14; i >= 0; i--) bits[nb++] = (int)((crc >> i) & 1u);
    /* After five equal bits the transmitter inserts their complement, which then
     * starts the next run. */
    int stuffed = 0, last = bits[0], run = 1;
    for (int i = 1; i < nb; i++) {
        if (bits[i] == last) run++;
        else { last = bits[i]; run = 1; }
        if (run == 5) { stuffed++; last = !last; run = 1; }
    }
    return nb + 13 + stuffed;   /* + CRC delim, ACK slot, ACK delim, EOF, IFS */
}

typedef struct { const char *what; int count; struct can_frame f; } row;

int main(int argc, char **argv)
{
    int json = 0;
    double poll_hz = 50.0;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--json")) json = 1;
        else if (!strcmp(argv[i], "--poll-hz") && i + 1 < argc) poll_hz = atof(argv[++i]);
        else {
            fprintf(stderr, "usage: %s [--json] [--poll-hz HZ]\n"
                    "  e.g. %s --poll-hz 50   (safety-board poll rate of rt_ctrl's default)\n",
                    argv[0], argv[0]);
            return 2;
        }
    }
    const wam_can_motor_props *mp = wam_can_motor_props_for(1, 175, NULL, 0);
    const wam_can_safety_props *sp = wam_can_safety_props_for(61, NULL, 0);

    /* One cycle as backend_can.c sends it, with a plausible pose and torques. */
    row r[4];
    wam_can_encode_get(&r[0].f, wam_can_id_group(WAM_CAN_GRP_WAM), mp->p);
    r[0].what = "GET P to group 4 (0x404)"; r[0].count = 1;
    r[1].f = (struct can_frame){ .can_id = wam_can_id_reply(4, WAM_CAN_GRP_POSITION), .len = 3 };
    wam_can_pos22_encode(-36744, r[1].f.data);                /* J4 at home, -18*3.13 rev */
    r[1].what = "position reply 0x4n3 (DLC 3)"; r[1].count = WAM_DOF;
    int16_t lo[4] = {0, -1262, 1192, 814}, hi[4] = {49, -81, 0, 0};
    wam_can_encode_torques(&r[2].f, WAM_CAN_GRP_LOWER, mp->t, lo);
    r[2].what = "packed torques 0x401 (DLC 8)"; r[2].count = 1;
    wam_can_encode_torques(&r[3].f, WAM_CAN_GRP_UPPER, mp->t, hi);
    r[3].what = "packed torques 0x402 (DLC 8)"; r[3].count = 1;

    int nom = 0, worst = 0, exact = 0, frames = 0, crit_nom = 0, crit_worst = 0;
    for (int i = 0; i < 4; i++) {
        nom += r[i].count * nominal_bits(r[i].f.len);
        worst += r[i].count * worst_bits(r[i].f.len);
        exact += r[i].count * exact_bits(&r[i].f);
        frames += r[i].count;
        if (i < 2) {
            crit_nom += r[i].count * nominal_bits(r[i].f.len);
            crit_worst += r[i].count * worst_bits(r[i].f.len);
        }
    }
    /* Safety poll: GET to node 10 + reply (MODE DLC 4 or PEN DLC 6), at poll_hz. */
    struct can_frame pg, pr;
    wam_can_encode_get(&pg, wam_can_id_node(WAM_CAN_SAFETY_ID), sp->pen);
    wam_can_encode_set(&pr, wam_can_id_reply(WAM_CAN_SAFETY_ID, WAM_CAN_GRP_PROPERTY), sp->pen,
                       0x0D3F1249, 4);
    int poll_worst = worst_bits(pg.len) + worst_bits(pr.len);
    int poll_nom = nominal_bits(pg.len) + nominal_bits(pr.len);

    const double rates[2] = {500.0, 1000.0};
    double load_nom[2], load_worst[2], load_poll[2];
    for (int k = 0; k < 2; k++) {
        load_nom[k] = 100.0 * nom * rates[k] / BITRATE;
        load_worst[k] = 100.0 * worst * rates[k] / BITRATE;
        load_poll[k] = 100.0 * (worst * rates[k] + poll_worst * poll_hz) / BITRATE;
    }
    double max_nom = BITRATE / nom, max_worst = BITRATE / worst;
    double max_worst_poll = (BITRATE - poll_worst * poll_hz) / worst;

    if (json) {
        printf("{\"frames_per_cycle\": %d, \"bits_nominal\": %d, \"bits_worst\": %d, "
               "\"bits_exact_example\": %d, \"critical_path_us_nominal\": %.0f, "
               "\"critical_path_us_worst\": %.0f, \"load_500hz_pct\": [%.1f, %.1f], "
               "\"load_1khz_pct\": [%.1f, %.1f], \"load_with_poll_worst_pct\": [%.1f, %.1f], "
               "\"max_rate_hz_nominal\": %.0f, \"max_rate_hz_worst\": %.0f, "
               "\"max_rate_hz_worst_with_poll\": %.0f, \"poll_hz\": %g}\n",
               frames, nom, worst, exact, crit_nom / BITRATE * 1e6, crit_worst / BITRATE * 1e6,
               load_nom[0], load_worst[0], load_nom[1], load_worst[1], load_poll[0], load_poll[1],
               max_nom, max_worst, max_worst_poll, poll_hz);
        return 0;
    }
    printf("CAN budget of one 7-DOF control cycle at 1 Mbit/s (frames built by rt_ctrl/hw/can/bus/wam_can.c)\n\n");
    printf("%-32s %5s %4s %8s %8s %8s\n", "frame", "count", "DLC", "nominal", "worst", "exact");
    for (int i = 0; i < 4; i++)
        printf("%-32s %5d %4d %8d %8d %8d\n", r[i].what, r[i].count, r[i].f.len,
               nominal_bits(r[i].f.len), worst_bits(r[i].f.len), exact_bits(&r[i].f));
    printf("%-32s %5d %4s %8d %8d %8d   bits per cycle\n", "total", frames, "", nom, worst, exact);
    printf("\ncycle bus time: %d us nominal, %d us worst-case stuffing\n", nom, worst);
    printf("critical path (request + 7 replies): %d us nominal, %d us worst\n", crit_nom, crit_worst);
    printf("bus load @500 Hz: %.1f %% nominal, %.1f %% worst\n", load_nom[0], load_worst[0]);
    printf("bus load @1 kHz:  %.1f %% nominal, %.1f %% worst\n", load_nom[1], load_worst[1]);
    printf("safety poll (GET + DLC 6 reply) at %g Hz: %d bits nominal, %d worst each; "
           "worst load with poll: %.1f %% @500 Hz, %.1f %% @1 kHz\n",
           poll_hz, poll_nom, poll_worst, load_poll[0], load_poll[1]);
    printf("highest cycle rate (100 %% bus, zero host time): %.0f Hz nominal, %.0f Hz worst, "
           "%.0f Hz worst with the poll\n", max_nom, max_worst, max_worst_poll);
    return 0;
}
