/*
 * abs_port_harness.c - runs a firmware tree of the porting interface (abs_port.h,
 * docs/porting.md) over a recorded stream of input events and writes its frames: the replay
 * harness of abs_harness.c for a tree instead of our app, on the Cortex-M4 under QEMU (PIL,
 * abs-bench pil-report --fw-src DIR).  It knows nothing of the tree but the four entry points,
 * so the image links the tree, cantools' generated code and this file alone.
 *
 * Input (little-endian):  "ABSP" u8 version=1, u32 tick_us, u8 n (1..31), n bytes of the
 *                         vehicle's name (a BenchVehicle name: abs_port_init's argument),
 *                         then events until the end of the file, as abs_harness.c's:
 *                           u8 kind (0 frame, 1 watchdog, 2 hello)
 *                           frame: u16 id, u8 length (<= 8), length bytes
 * Output, per event:      u8 count, u32 SysTick counts the call took,
 *                         count x (u16 id, u8 length, length bytes)
 * Trailer:                u8 0xFF, u32 events, u32 stack bytes used (painting), u32 0, u32 0
 *                         (abs_harness.c's sizes of our app's structures: a tree's state is its
 *                         static storage, which the link map gives)
 * Exit status: 0, or 2 (unreadable/ malformed input), 3 (abs_port_init refused the vehicle
 * or the tick), 4 (a reply beyond the interface's bounds: more than ABS_PORT_MAX_OUT frames,
 * a frame longer than ABS_PORT_FRAME_MAX_LEN or with an extended identifier).
 */
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#include "abs_platform.h"
#include "abs_port.h"
#include "abs_stack_paint.h"

#define HEADER_BYTES 10u
#define NAME_MAX_BYTES 31u
#define STANDARD_ID_MAX 0x7FFu


/* The names differ from abs_harness.c's helpers of the same job: the MISRA gate analyses both
 * programs in one run, and internal identifiers must be unique across them (rule 5.9). */
static bool port_read_exact(FILE *in, void *buf, size_t n)
{
    return fread(buf, 1, n, in) == n;
}

static void port_put_u32(FILE *out, uint32_t v)
{
    uint8_t b[4] = {(uint8_t)v, (uint8_t)(v >> 8), (uint8_t)(v >> 16), (uint8_t)(v >> 24)};
    (void)fwrite(b, 1, 4, out);
}

/* Whether the reply keeps the interface's bounds (abs_port.h). */
static bool reply_ok(const abs_port_frame_t *frames, uint32_t count)
{
    bool ok = (count <= (uint32_t)ABS_PORT_MAX_OUT);
    for (uint32_t i = 0; ok && (i < count); i++) {
        ok = (frames[i].len <= (uint8_t)ABS_PORT_FRAME_MAX_LEN)
             && (frames[i].id <= STANDARD_ID_MAX);
    }
    return ok;
}

static void port_put_frames(FILE *out, const abs_port_frame_t *frames, uint32_t count,
                            uint32_t counts)
{
    uint8_t n = (uint8_t)count;
    (void)fwrite(&n, 1, 1, out);
    port_put_u32(out, counts);
    for (uint32_t i = 0; i < count; i++) {
        uint8_t head[3] = {(uint8_t)frames[i].id, (uint8_t)(frames[i].id >> 8), frames[i].len};
        (void)fwrite(head, 1, 3, out);
        (void)fwrite(frames[i].data, 1, frames[i].len, out);
    }
}

/* Whether the header is this format's: the magic "ABSP", version 1, a name of 1..31 bytes. */
static bool header_ok(const uint8_t *header)
{
    return (header[0] == (uint8_t)'A') && (header[1] == (uint8_t)'B')
           && (header[2] == (uint8_t)'S') && (header[3] == (uint8_t)'P') && (header[4] == 1u)
           && (header[9] != 0u) && (header[9] <= NAME_MAX_BYTES);
}

/* One event of the stream (its kind already read) through the tree: 0, or the exit status. */
static int replay_event(FILE *in, FILE *out, uint8_t kind)
{
    /* Static, not on the stack: this frame stays within the 64 bytes paint_stack leaves
     * above the painted region, so the painting counts the tree's calls and not the harness'. */
    static abs_port_frame_t frame;
    static abs_port_frame_t frames[ABS_PORT_MAX_OUT];
    int status = 0;
    uint32_t count = 0;
    uint32_t t0 = 0;
    uint32_t t1 = 0;
    if (kind == 0u) {
        uint8_t head[3];
        if (!port_read_exact(in, head, 3) || (head[2] > (uint8_t)ABS_PORT_FRAME_MAX_LEN)
            || !port_read_exact(in, frame.data, head[2])) {
            status = 2;
        } else {
            frame.id = (uint32_t)head[0] | ((uint32_t)head[1] << 8);
            frame.len = head[2];
            t0 = abs_platform_counter();
            count = abs_port_on_frame(&frame, frames);
            t1 = abs_platform_counter();
        }
    } else if (kind == 1u) {
        t0 = abs_platform_counter();
        count = abs_port_on_watchdog(frames);
        t1 = abs_platform_counter();
    } else if (kind == 2u) {
        t0 = abs_platform_counter();
        count = abs_port_hello(frames);
        t1 = abs_platform_counter();
    } else {
        status = 2;
    }
    if ((status == 0) && !reply_ok(frames, count)) {
        status = 4;
    }
    if (status == 0) {
        port_put_frames(out, frames, count, (t0 - t1) & ABS_PLATFORM_COUNTER_MASK);
    }
    return status;
}

int main(int argc, char **argv)
{
    FILE *in;
    FILE *out;
    uint8_t header[HEADER_BYTES];
    char name[NAME_MAX_BYTES + 1u];
    uint32_t events = 0;
    int status = 0;
    abs_platform_init();
    in = abs_platform_open(argc, argv, 0);
    out = abs_platform_open(argc, argv, 1);
    if ((in == NULL) || (out == NULL) || !port_read_exact(in, header, sizeof header)
        || !header_ok(header) || !port_read_exact(in, name, header[9])) {
        status = 2;
    } else {
        uint32_t tick_us = (uint32_t)header[5] | ((uint32_t)header[6] << 8)
                           | ((uint32_t)header[7] << 16) | ((uint32_t)header[8] << 24);
        name[header[9]] = '\0';
        if (abs_port_init(name, tick_us) != 0) {
            status = 3;
        }
    }
    if (status == 0) {
        uint8_t *stack_top = paint_stack();
        uint8_t kind;
        uint8_t end = 0xFFu;
        while ((status == 0) && port_read_exact(in, &kind, 1)) {
            status = replay_event(in, out, kind);
            events++;
        }
        if (status == 0) {
            (void)fwrite(&end, 1, 1, out);
            port_put_u32(out, events);
            port_put_u32(out, stack_used(stack_top));
            port_put_u32(out, 0u);
            port_put_u32(out, 0u);
            (void)fclose(out);
            (void)fclose(in);
        }
    }
    abs_platform_exit(status);
    return status;
}
