/*
 * abs_valve_control.c - see abs_valve_control.h; the Python in ecu/valve_control.py is the
 * specification, line for line (the same names, the same order of operations).
 */
#include "abs_valve_control.h"

#include "abs_q15.h"

/* floor(sqrt(x)), restoring, two bits a step (intmath.py isqrt_u64): root + bit <= 2^63. */
uint64_t abs_isqrt_u64(uint64_t x)
{
    uint64_t root = 0;
    uint64_t bit = (uint64_t)1 << 62;
    while (bit > x) {
        bit >>= 2;
    }
    while (bit != 0) {
        if (x >= root + bit) {
            x -= root + bit;
            root = (root >> 1) + bit;
        } else {
            root >>= 1;
        }
        bit >>= 2;
    }
    return root;
}

/* A valve over one tick (valve_control.py valve_area): its open area (the sum of its opening
 * after each step, in 1/travel) and its opening at the end; steps, travel <= 100. */
int32_t abs_valve_area(int32_t *opening, int open_first, int32_t open_steps, int32_t steps,
                       int32_t travel)
{
    int32_t area = 0;
    int32_t o = *opening;
    int32_t j;
    for (j = 0; j < steps; j++) {
        int commanded = open_first ? j < open_steps : j >= steps - open_steps;
        if (commanded && o < travel) {
            o += 1;
        } else if (!commanded && o > 0) {
            o -= 1;
        }
        area += o;
    }
    *opening = o;
    return area;
}

/* The fewest steps open (<= steps) whose area reaches wanted_area (valve_control.py
 * _shortest_open). */
static int32_t shortest_open(int32_t opening, int open_first, int32_t wanted_area, int32_t steps,
                             int32_t travel)
{
    int32_t n;
    for (n = 0; n < steps; n++) {
        int32_t o = opening;
        if (abs_valve_area(&o, open_first, n, steps, travel) >= wanted_area) {
            return n;
        }
    }
    return steps;
}

/* K*sqrt(|to - from|*(p + p0)) rounded to mbar per valve step (valve_control.py
 * build_rate_mbar): the product < 6.5e10 (uint64), the root < 2.6e5, times K < 2^16 in int64. */
int32_t abs_valve_build_rate_mbar(int32_t gain_q20, int32_t from_mbar, int32_t to_mbar,
                                  int32_t pressure_mbar, int32_t floor_mbar)
{
    int64_t drop = to_mbar > from_mbar ? (int64_t)to_mbar - from_mbar
                                       : (int64_t)from_mbar - to_mbar;
    uint64_t root = abs_isqrt_u64((uint64_t)drop * (uint64_t)((int64_t)pressure_mbar
                                                             + floor_mbar));
    return (int32_t)(((int64_t)gain_q20 * (int64_t)root + ((int64_t)1 << 19)) >> 20);
}

int abs_valve_control_init(abs_valve_control_t *valves, const abs_valve_calibration_t *cal,
                           int32_t tick_us)
{
    if (tick_us <= 0 || cal->valve_step_us <= 0 || tick_us % cal->valve_step_us != 0
        || tick_us / cal->valve_step_us > 100) {
        return -1;
    }
    valves->cal = *cal;
    valves->steps = tick_us / cal->valve_step_us;
    /* Rounded up, as -(-a // b) in Python for a >= 0, b > 0. */
    valves->run_on_ticks = (int32_t)(((int64_t)cal->pump_run_on_ms * 1000 + tick_us - 1)
                                     / tick_us);
    abs_valve_control_reset(valves);
    return 0;
}

void abs_valve_control_reset(abs_valve_control_t *valves)
{
    int i;
    for (i = 0; i < ABS_VALVE_CHANNELS; i++) {
        valves->pressure_mbar[i] = 0;
    }
    valves->pump_ticks = 0;
    for (i = 0; i < ABS_VALVE_CHANNELS; i++) {
        valves->inlet_opening[i] = valves->cal.inlet_travel_steps;
        valves->outlet_opening[i] = 0;
    }
}

int32_t abs_valve_master_mbar(const abs_valve_control_t *valves, int32_t front_demand_dnm)
{
    int32_t raw = (int32_t)(((int64_t)front_demand_dnm * valves->cal.mbar_per_dnm_q10[0]
                             + (1 << 9)) >> 10);
    return abs_sat_range_i32(raw, 0, valves->cal.max_mbar);
}

/* A channel's model pressure as brake torque (ValveControl.applied_torques_dnm): pressure * 2^10
 * (< 2^31, the pressure <= 2.5e5 mbar; int64 all the same) over the Q10 gain, rounded (both
 * >= 0, so the division is Python's floor), saturated to the command's uint16. */
int32_t abs_valve_applied_dnm(const abs_valve_control_t *valves, int32_t channel)
{
    int64_t gain = valves->cal.mbar_per_dnm_q10[channel];
    int64_t scaled = (int64_t)valves->pressure_mbar[channel] * 1024;
    return abs_sat_range_i32((int32_t)((scaled + (gain / 2)) / gain), 0, 65535);
}

/* ceil(num / den) for num > 0, den > 0 (Python's -(-num // den)). */
static int32_t ceil_div(int32_t num, int32_t den)
{
    return (num + den - 1) / den;
}

void abs_valve_control_step(abs_valve_control_t *valves, const uint16_t torque_dnm[4],
                            int32_t controlled_mask, int32_t front_demand_dnm,
                            abs_valve_command_t *command)
{
    const abs_valve_calibration_t *cal = &valves->cal;
    int32_t steps = valves->steps;
    int32_t master = abs_valve_master_mbar(valves, front_demand_dnm);
    int i;
    int32_t in_travel = cal->inlet_travel_steps;
    int32_t out_travel = cal->outlet_travel_steps;
    for (i = 0; i < ABS_VALVE_CHANNELS; i++) {
        int32_t p = valves->pressure_mbar[i];
        int32_t opened = steps;  /* inlet open steps at the tick's end (de-energised then) */
        int32_t dumped = 0;      /* outlet open steps from the tick's start */
        int32_t rate_in = abs_valve_build_rate_mbar(cal->build_gain_q20[i], p, master, p,
                                                    cal->floor_mbar);
        int32_t rate_out = p > cal->accumulator_mbar
            ? abs_valve_build_rate_mbar(cal->dump_gain_q20[i], p, cal->accumulator_mbar, p,
                                        cal->floor_mbar)
            : 0;
        int32_t target = abs_sat_range_i32(
            (int32_t)(((int64_t)torque_dnm[i] * cal->mbar_per_dnm_q10[i] + (1 << 9)) >> 10), 0,
            master);
        int32_t area_in;
        int32_t area_out;
        int32_t built;
        if (((controlled_mask >> i) & 1) != 0 && target < master) {
            opened = 0;
            if (target > p + cal->hold_band_mbar && rate_in > 0) {
                int32_t wanted = abs_sat_range_i32(ceil_div(target - p, rate_in), 0, steps)
                                 * in_travel;
                opened = shortest_open(valves->inlet_opening[i], 0, wanted, steps, in_travel);
            } else if (target + cal->hold_band_mbar < p && rate_out > 0) {
                int32_t wanted = abs_sat_range_i32(ceil_div(p - target, rate_out), 0, steps)
                                 * out_travel;
                dumped = shortest_open(valves->outlet_opening[i], 1, wanted, steps, out_travel);
            }
        }
        area_in = abs_valve_area(&valves->inlet_opening[i], 0, opened, steps, in_travel);
        area_out = abs_valve_area(&valves->outlet_opening[i], 1, dumped, steps, out_travel);
        built = (rate_in * area_in + (in_travel >> 1)) / in_travel;
        p = master >= p ? abs_sat_range_i32(p + built, 0, master)
                        : abs_sat_range_i32(p - built, master, cal->max_mbar);
        if (rate_out != 0 && area_out != 0) {
            p = abs_sat_range_i32(p - (rate_out * area_out + (out_travel >> 1)) / out_travel,
                                  cal->accumulator_mbar, cal->max_mbar);
        }
        command->inlet_on[i] = (uint8_t)(steps - opened);
        command->outlet_on[i] = (uint8_t)dumped;
        valves->pressure_mbar[i] = p;
    }
    if ((controlled_mask & ((1 << ABS_VALVE_CHANNELS) - 1)) != 0) {
        valves->pump_ticks = valves->run_on_ticks;
    } else if (valves->pump_ticks > 0) {
        valves->pump_ticks -= 1;
    }
    command->pump = valves->pump_ticks > 0 ? 1u : 0u;
}
