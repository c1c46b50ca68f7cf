/*
 * The closed loop of host_sim/closed_loop.py in C: plant, ARVA receiver, estimator noise,
 * faults and the generated controller, tick by tick, for a whole run in one call.
 *
 * Compiled by host_sim/compiled_loop.py into one cffi extension together with the casadi C
 * of the plant tick (arva_plant_tick) and the generated controller library (arva_es_tick).
 * The run description cl_run_t is declared once, in compiled_loop.py, and prepended to this
 * file.  Every operation follows the Python loop in the same order and in double precision
 * (numpy's order of summation for 3-vectors is sequential: (a + b) + c), so that the
 * controller sees the same bits; random numbers are drawn by numpy before the call.
 *
 * With r->locate_every > 0 the loop is also the caller of the localisation unit, as
 * host_sim/locate_run.py LocateFeed is (firmware/CONTROLLER.md, "Where the dig point comes
 * from"): the latest published estimate goes into each input before the tick, the sample the
 * tick accepted is pushed with that tick's position after it, and the work step runs on every
 * locate_every-th tick (tick 0 included).
 *
 * The ES-only flight of a mission (host_sim/campaign_run.py fly_and_judge) is the same run
 * with the localisation off: the controller's inputs differ only in the dig fields (zero),
 * and only once the localisation has published.  With checkpoint_mode RECORD the mission
 * also ticks a copy of the controller with the ES-only input on those ticks; while the copy's
 * state and output are the mission's, byte for byte, the two flights are one (same plant,
 * receiver and fault state, same noise).  At the first tick where they differ the ES-only
 * world (plant, measurement, receiver, fault memory, controller state, that tick's input and
 * output) is saved in r->checkpoint; checkpoint_mode RESUME flies the ES-only flight on from
 * there: the same bits as flying it from tick 0, without the shared prefix.
 */

#include <math.h>
#include <string.h>

#define CL_N_STATE 22
#define CL_N_MEAS 12

static int cl_active(const cl_fault_t *f, double t)
{
    if (f->kind == CL_POSITION_STEP)
        return t >= f->onset_s;
    return f->onset_s <= t && t < f->onset_s + f->duration_s;
}

static int cl_any_active(const cl_run_t *r, int32_t kind, double t)
{
    for (int32_t i = 0; i < r->n_faults; ++i)
        if (r->faults[i].kind == kind && cl_active(&r->faults[i], t))
            return 1;
    return 0;
}

/* |h(p) + w| of the receiver at true position pos (host_sim/arva_sensor.py ArvaSensor.measure). */
static double cl_arva_measure(const cl_run_t *r, const double pos[3], const double ball[3])
{
    double p[3], w[3], h[3];
    for (int i = 0; i < 3; ++i) {
        w[i] = r->arva_bias[i] + ball[i];
        p[i] = pos[i] - r->victim_ned[i];
    }
    const double r2 = (p[0] * p[0] + p[1] * p[1]) + p[2] * p[2];
    const double pm = (p[0] * r->moment_dir[0] + p[1] * r->moment_dir[1]) + p[2] * r->moment_dir[2];
    const double den = r->four_pi * pow(r2, 2.5);
    for (int i = 0; i < 3; ++i)
        h[i] = ((3.0 * pm * p[i] - r2 * r->moment_dir[i]) / den) + w[i];
    const double hm = sqrt((h[0] * h[0] + h[1] * h[1]) + h[2] * h[2]);
    return (hm >= r->detect_field) ? hm : 0.0; /* out of range: no signal */
}

/* Steps 3-5 of host_sim/faults.py on the noisy measurement m (in place). */
static void cl_fault_measurement(const cl_run_t *r, double t, double m[CL_N_MEAS],
                                 double last[CL_N_MEAS], int *have_last)
{
    for (int32_t i = 0; i < r->n_faults; ++i) {
        const cl_fault_t *f = &r->faults[i];
        if ((f->kind == CL_POSITION_STEP || f->kind == CL_POSITION_GLITCH) && cl_active(f, t))
            for (int j = 0; j < 3; ++j)
                m[j] += f->offset_ned[j];
    }
    if (*have_last && cl_any_active(r, CL_FROZEN_MEASUREMENTS, t)) {
        memcpy(m, last, sizeof(double) * CL_N_MEAS);
    } else {
        memcpy(last, m, sizeof(double) * CL_N_MEAS);
        *have_last = 1;
    }
    for (int32_t i = 0; i < r->n_faults; ++i) {
        const cl_fault_t *f = &r->faults[i];
        if (!cl_active(f, t))
            continue;
        int lo = -1, hi = -1;
        if (f->kind == CL_NAV_INVALID_ALL) { lo = 0; hi = 12; }
        else if (f->kind == CL_POSVEL_INVALID) { lo = 0; hi = 6; }
        else if (f->kind == CL_ATTITUDE_INVALID) { lo = 6; hi = 12; }
        for (int j = lo; j < hi; ++j)
            m[j] = NAN;
    }
}

/* LocateFeed.fill: the latest published estimate into the next input (zeros before one). */
static void cl_locate_fill(arva_es_input_t *in, const arva_es_locate_estimate_t *est, int have)
{
    in->dig_valid = have ? 1 : 0;
    for (int i = 0; i < 2; ++i)
        in->dig_plane_m[i] = have ? est->dig_plane_m[i] : 0.0f;
    in->dig_radius_m = have ? est->radius_m : 0.0f;
}

/* LocateFeed.after_tick: push the accepted sample of tick k, step on the work ticks and
 * record what was published. */
static void cl_locate_after_tick(cl_run_t *r, arva_es_locate_state_t *loc,
                                 arva_es_locate_estimate_t *est, int *have, int32_t k,
                                 const arva_es_input_t *in, uint32_t status)
{
    if (status & ARVA_ES_STATUS_ARVA_ACCEPTED) {
        const uint32_t bits = arva_es_locate_push(loc, in->pos_ned_m, in->field_strength);
        if (r->first_sample_tick < 0 && (bits & ARVA_ES_LOCATE_PUSH_ACCEPTED))
            r->first_sample_tick = k;
    }
    if (k % r->locate_every == 0) {
        ++r->locate_calls;
        if (arva_es_locate_step(loc, est) & ARVA_ES_LOCATE_STEP_PUBLISHED) {
            *have = 1;
            r->estimate_tick[r->n_estimates] = k;
            r->estimates[r->n_estimates] = *est;
            ++r->n_estimates;
        }
    }
}

/* The end of tick k after the controller: the flip check, the command, the plant step.
 * Returns CL_ABORT_NONE to go on. */
static int32_t cl_plant_step(const cl_run_t *r, cl_world_t *w, const arva_es_output_t *out)
{
    double u[4], x_next[CL_N_STATE];
    const double *arg[3];
    double *res[2];
    casadi_int iw[CL_PLANT_IW + 1];
    casadi_real wk[CL_PLANT_W + 1];

    if (r->stop_when_flipped && !(cos(w->meas[6]) * cos(w->meas[7]) > r->cos_flip))
        return CL_ABORT_FLIPPED;
    u[0] = out->thrust_n;
    for (int i = 0; i < 3; ++i)
        u[1 + i] = out->torque_nm[i];
    if (!(isfinite(u[0]) && isfinite(u[1]) && isfinite(u[2]) && isfinite(u[3])))
        return CL_ABORT_COMMAND;
    arg[0] = w->x; arg[1] = u; arg[2] = r->wind_ned;
    res[0] = x_next; res[1] = w->meas;
    arva_plant_tick(arg, res, iw, wk, 0);
    memcpy(w->x, x_next, sizeof x_next);
    return CL_ABORT_NONE;
}

/* The ES-only input of a mission input: the same words, no dig estimate (as cl_locate_fill
 * before the first estimate, and as a flight without the localisation that never fills them). */
static void cl_es_only_input(arva_es_input_t *es_in, const arva_es_input_t *in)
{
    memcpy(es_in, in, sizeof *es_in);
    cl_locate_fill(es_in, NULL, 0);
}

int32_t cl_run(cl_run_t *r)
{
    double m[CL_N_MEAS];
    cl_world_t w;
    arva_es_input_t in;
    static arva_es_locate_state_t loc;          /* ~6 kB: off the stack */
    arva_es_locate_estimate_t est;
    int have_est = 0;
    int shadow = r->checkpoint_mode == CL_CHECKPOINT_RECORD && r->locate_every > 0;
    int32_t k0 = 0;

    r->aborted = CL_ABORT_NONE;
    r->n_estimates = 0;
    r->locate_calls = 0;
    r->first_sample_tick = -1;
    memset(&est, 0, sizeof est);
    if (r->locate_every > 0)
        arva_es_locate_init(&loc);
    if (shadow)
        r->checkpoint->tick = -1;
    if (r->checkpoint_mode == CL_CHECKPOINT_RESUME) {
        const cl_checkpoint_t *c = r->checkpoint;
        memcpy(&w, &c->world, sizeof w);
        memcpy(&in, &c->in, sizeof in);
        k0 = c->tick;
        memcpy(&r->true_state[(size_t)k0 * CL_N_MEAS], w.meas, sizeof w.meas);
        r->outputs[k0] = c->out;
        r->inputs[k0] = in;
        r->aborted = cl_plant_step(r, &w, &r->outputs[k0]);
        if (r->aborted != CL_ABORT_NONE)
            return k0 + 1;
        ++k0;
    } else {
        memcpy(w.x, r->x0, sizeof w.x);
        memcpy(w.meas, r->meas0, sizeof w.meas);
        w.have_last = 0;
        w.sample = 0;
        w.sensor_held = NAN;
        w.delivered_held = NAN;
        arva_es_init(&w.state);
        memset(&in, 0, sizeof in);
    }

    for (int32_t k = k0; k < r->n_ticks; ++k) {
        const double t = (double)k * r->dt;
        memcpy(&r->true_state[(size_t)k * CL_N_MEAS], w.meas, sizeof w.meas);
        int32_t is_new = 0;
        if (k % r->ticks_per_arva == 0) {
            w.sensor_held = cl_arva_measure(r, w.x, &r->arva_ball[(size_t)w.sample * 3]);
            ++w.sample;
            is_new = 1;
        }
        double h = w.sensor_held;
        for (int i = 0; i < CL_N_MEAS; ++i)
            m[i] = r->nav_noise ? w.meas[i] + r->nav_noise[(size_t)k * CL_N_MEAS + i] * r->noise_sigma[i] : w.meas[i];
        cl_fault_measurement(r, t, m, w.last, &w.have_last);
        if (cl_any_active(r, CL_ARVA_SILENCE, t)) {
            h = w.delivered_held;
            is_new = 0;
        } else {
            if (is_new) {
                for (int32_t i = 0; i < r->n_faults; ++i) {
                    const cl_fault_t *f = &r->faults[i];
                    if (f->kind != CL_ARVA_OUTLIER || !cl_active(f, t))
                        continue;
                    if (f->variant == CL_OUTLIER_SCALE) h = f->magnitude * h;
                    else if (f->variant == CL_OUTLIER_MIN_FIELD) h = r->min_field;
                    else if (f->variant == CL_OUTLIER_MAX_FIELD) h = r->max_field;
                    else h = NAN;
                }
                w.delivered_held = h;
            }
            h = w.delivered_held;
        }
        for (int i = 0; i < 3; ++i) {
            in.pos_ned_m[i] = (float)m[i];
            in.vel_ned_mps[i] = (float)m[3 + i];
            in.euler_rad[i] = (float)m[6 + i];
            in.rates_body_rps[i] = (float)m[9 + i];
        }
        in.field_strength = (float)h;
        in.arva_new = is_new;
        if (r->locate_every > 0)
            cl_locate_fill(&in, &est, have_est);
        arva_es_output_t *out = &r->outputs[k];
        if (shadow && have_est) {                /* the inputs differ: tick the ES-only copy too */
            cl_checkpoint_t *c = r->checkpoint;
            memcpy(&c->world, &w, sizeof w);
            cl_es_only_input(&c->in, &in);
            arva_es_tick(&c->world.state, &c->in, &c->out);
            arva_es_tick(&w.state, &in, out);
            if (memcmp(&c->world.state, &w.state, sizeof w.state) != 0
                    || memcmp(&c->out, out, sizeof *out) != 0) {
                c->tick = k;                     /* the flights part here */
                shadow = 0;
            }
        } else {
            arva_es_tick(&w.state, &in, out);
        }
        r->inputs[k] = in;
        if (r->locate_every > 0)
            cl_locate_after_tick(r, &loc, &est, &have_est, k, &in, out->status);
        r->aborted = cl_plant_step(r, &w, out);
        if (r->aborted != CL_ABORT_NONE)
            return k + 1;
    }
    r->aborted = CL_ABORT_NONE;
    return r->n_ticks;
}
