/*
 * The closed loop of host_sim/loops/closed_loop.py in C: plant, ARVA receiver, estimator noise,
 * faults and the generated controller, tick by tick, for a whole run in one call.
 *
 * Compiled by host_sim/loops/compiled_loop.py into one cffi extension together with the casadi C
 * of the plant tick (arva_plant_tick), its 2-lane form (arva_plant_pair, host_sim/plant/plant_pair.py)
 * and the generated controller library (arva_es_tick).  The run description cl_run_t is
 * declared once, in compiled_loop.py, and prepended to this file.  Every operation follows
 * the Python loop in the same order and in double precision (numpy's order of summation for
 * 3-vectors is sequential: (a + b) + c), so that the controller sees the same bits; random
 * numbers are drawn by numpy before the call.
 *
 * With r->locate_every > 0 the loop is also the caller of the localisation unit, as
 * host_sim/loops/locate_run.py LocateFeed is (firmware/CONTROLLER.md, "Where the dig point comes
 * from"): the latest published estimate goes into each input before the tick, the sample the
 * tick accepted is pushed with that tick's position after it, and the work step runs on every
 * locate_every-th tick (tick 0 included).  It calls the unit's tracks (firmware/LOCATE.md,
 * "Tracks") with the receiver's one transmitter as track 0: slot 0 makes the single unit's calls.
 *
 * The ES-only flight of a mission (host_sim/campaigns/run.py fly_and_judge) is the same run
 * with the localisation off: the controller's inputs differ only in the dig fields (zero),
 * and only once the localisation has published.  With r->es_only the mission call flies it
 * too, into the es_* arrays.  From the first estimate on, a second controller state ticks on
 * the ES-only inputs; while its plant command (thrust, torques) is the mission's, bit for
 * bit, the two vehicles are one (same plant, receiver and fault state, same noise), and only
 * the controller words differ.  At the first tick where the commands differ (DIG entry) the
 * ES-only vehicle becomes a world of its own, and from then on both vehicles go through one
 * 2-lane plant tick: the same bits as flying the ES-only run alone from tick 0.
 */

#include <math.h>
#include <string.h>

#define CL_N_STATE 22
#define CL_N_MEAS 12

static int cl_active(const cl_fault_t *f, double t)
{
    if (f->kind == CL_POSITION_STEP || f->kind == CL_POSITION_RESET)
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

/* |h(p) + w| of the receiver at true position pos (host_sim/plant/receiver.py ArvaSensor.measure). */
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

/* The reset words at time t (FaultScenario.reset_words): the position_reset faults active then. */
static void cl_reset_words(const cl_run_t *r, double t, arva_es_input_t *in)
{
    double on_xy = -INFINITY, on_z = -INFINITY;
    in->xy_reset_counter = 0u;
    in->z_reset_counter = 0u;
    in->delta_xy_m[0] = 0.0f;
    in->delta_xy_m[1] = 0.0f;
    in->delta_z_m = 0.0f;
    for (int32_t i = 0; i < r->n_faults; ++i) {
        const cl_fault_t *f = &r->faults[i];
        if (f->kind != CL_POSITION_RESET || !cl_active(f, t))
            continue;
        if (f->offset_ned[0] != 0.0 || f->offset_ned[1] != 0.0) {
            ++in->xy_reset_counter;
            if (f->onset_s >= on_xy) {
                on_xy = f->onset_s;
                in->delta_xy_m[0] = (float)f->offset_ned[0];
                in->delta_xy_m[1] = (float)f->offset_ned[1];
            }
        }
        if (f->offset_ned[2] != 0.0) {
            ++in->z_reset_counter;
            if (f->onset_s >= on_z) {
                on_z = f->onset_s;
                in->delta_z_m = (float)f->offset_ned[2];
            }
        }
    }
}

/* Steps 3-5 of host_sim/plant/faults.py on the noisy measurement m (in place); *last_t: the
 * time of the tick whose values are delivered (the reset words' time). */
static void cl_fault_measurement(const cl_run_t *r, double t, double m[CL_N_MEAS],
                                 double last[CL_N_MEAS], int *have_last, double *last_t)
{
    for (int32_t i = 0; i < r->n_faults; ++i) {
        const cl_fault_t *f = &r->faults[i];
        if ((f->kind == CL_POSITION_STEP || f->kind == CL_POSITION_RESET || f->kind == CL_POSITION_GLITCH)
                && cl_active(f, t))
            for (int j = 0; j < 3; ++j)
                m[j] += f->offset_ned[j];
    }
    if (*have_last && cl_any_active(r, CL_FROZEN_MEASUREMENTS, t)) {
        memcpy(m, last, sizeof(double) * CL_N_MEAS);
    } else {
        memcpy(last, m, sizeof(double) * CL_N_MEAS);
        *have_last = 1;
        *last_t = t;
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
    in->dig_depth_m = have ? est->depth_m : 0.0f;
}

/* LocateFeed.after_tick: push the accepted sample of tick k at its mission-frame position
 * (the input's less the output's shift, in float), step on the work ticks and record what was
 * published. */
static void cl_locate_after_tick(cl_run_t *r, arva_es_locate_tracks_t *loc,
                                 arva_es_locate_estimate_t *est, int *have, int32_t k,
                                 const arva_es_input_t *in, const arva_es_output_t *out)
{
    if (out->status & ARVA_ES_STATUS_ARVA_ACCEPTED) {
        float pos[3];
        for (int i = 0; i < 3; ++i)
            pos[i] = in->pos_ned_m[i] - out->nav_shift_ned_m[i];
        const uint32_t bits = arva_es_locate_tracks_push(loc, pos, in->field_strength, 0, 0u);
        if (r->first_sample_tick < 0 && (bits & ARVA_ES_LOCATE_PUSH_ACCEPTED))
            r->first_sample_tick = k;
    }
    if (k % r->locate_every == 0) {
        ++r->locate_calls;
        if (arva_es_locate_tracks_step(loc) & ARVA_ES_LOCATE_STEP_PUBLISHED) {
            *est = loc->est[0];
            *have = 1;
            r->estimate_tick[r->n_estimates] = k;
            r->estimates[r->n_estimates] = *est;
            ++r->n_estimates;
        }
    }
}

/* The end of tick k after the controller: the flip check and the command u of out.
 * Returns CL_ABORT_NONE to go on.  Inside r->flip_free_rad in roll and pitch the flip test
 * cos(roll) cos(pitch) > cos_flip holds for sure (compiled_loop.py), so cos is not called. */
static int32_t cl_command(const cl_run_t *r, const cl_world_t *w, const arva_es_output_t *out, double u[4])
{
    if (r->stop_when_flipped && !(fabs(w->meas[6]) < r->flip_free_rad && fabs(w->meas[7]) < r->flip_free_rad)
            && !(cos(w->meas[6]) * cos(w->meas[7]) > r->cos_flip))
        return CL_ABORT_FLIPPED;
    u[0] = out->thrust_n;
    for (int i = 0; i < 3; ++i)
        u[1 + i] = out->torque_nm[i];
    if (!(isfinite(u[0]) && isfinite(u[1]) && isfinite(u[2]) && isfinite(u[3])))
        return CL_ABORT_COMMAND;
    return CL_ABORT_NONE;
}

/* The plant tick of one world under command u. */
static void cl_plant(const cl_run_t *r, cl_world_t *w, const double u[4])
{
    double x_next[CL_N_STATE];
    const double *arg[3] = {w->x, u, r->wind_ned};
    double *res[2] = {x_next, w->meas};
    casadi_int iw[CL_PLANT_IW + 1];
    casadi_real wk[CL_PLANT_W + 1];
    arva_plant_tick(arg, res, iw, wk, 0);
    memcpy(w->x, x_next, sizeof x_next);
}

/* The plant ticks of two worlds, one in each lane (the bits of two cl_plant calls). */
static void cl_plant_two(const cl_run_t *r, cl_world_t *a, const double ua[4], cl_world_t *b, const double ub[4])
{
    double xa[CL_N_STATE], xb[CL_N_STATE];
    const double *arg_a[3] = {a->x, ua, r->wind_ned}, *arg_b[3] = {b->x, ub, r->wind_ned};
    double *res_a[2] = {xa, a->meas}, *res_b[2] = {xb, b->meas};
    arva_plant_pair(arg_a, res_a, arg_b, res_b);
    memcpy(a->x, xa, sizeof xa);
    memcpy(b->x, xb, sizeof xb);
}

/* Exported for tests/host_sim/test_plant_pair.py: one plant tick of each of two states, in
 * two lanes (pair != 0) or by two scalar calls. */
void cl_plant_ticks(const double *wind, const double *x0, const double *u0, const double *x1, const double *u1,
                    double *x_next0, double *meas0, double *x_next1, double *meas1, int32_t pair)
{
    const double *arg0[3] = {x0, u0, wind}, *arg1[3] = {x1, u1, wind};
    double *res0[2] = {x_next0, meas0}, *res1[2] = {x_next1, meas1};
    casadi_int iw[CL_PLANT_IW + 1];
    casadi_real wk[CL_PLANT_W + 1];
    if (pair) {
        arva_plant_pair(arg0, res0, arg1, res1);
    } else {
        arva_plant_tick(arg0, res0, iw, wk, 0);
        arva_plant_tick(arg1, res1, iw, wk, 0);
    }
}

/* The ES-only input of a mission input: the same words, no dig estimate (as cl_locate_fill
 * before the first estimate, and as a flight without the localisation that never fills them). */
static void cl_es_only_input(arva_es_input_t *es_in, const arva_es_input_t *in)
{
    memcpy(es_in, in, sizeof *es_in);
    cl_locate_fill(es_in, NULL, 0);
}

/* Tick k's measurement of world w (receiver sample, estimator noise, faults) into in, the
 * dig fields aside. */
static void cl_sense(const cl_run_t *r, cl_world_t *w, int32_t k, arva_es_input_t *in)
{
    const double t = (double)k * r->dt;
    double m[CL_N_MEAS];
    int32_t is_new = 0;
    if (k % r->ticks_per_arva == 0) {
        w->sensor_held = cl_arva_measure(r, w->x, &r->arva_ball[(size_t)w->sample * 3]);
        ++w->sample;
        is_new = 1;
    }
    double h = w->sensor_held;
    for (int i = 0; i < CL_N_MEAS; ++i)
        m[i] = r->nav_noise ? w->meas[i] + r->nav_noise[(size_t)k * CL_N_MEAS + i] * r->noise_sigma[i] : w->meas[i];
    cl_fault_measurement(r, t, m, w->last, &w->have_last, &w->last_t);
    if (cl_any_active(r, CL_ARVA_SILENCE, t)) {
        h = w->delivered_held;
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
            w->delivered_held = h;
        }
        h = w->delivered_held;
    }
    for (int i = 0; i < 3; ++i) {
        in->pos_ned_m[i] = (float)m[i];
        in->vel_ned_mps[i] = (float)m[3 + i];
        in->euler_rad[i] = (float)m[6 + i];
        in->rates_body_rps[i] = (float)m[9 + i];
    }
    in->field_strength = (float)h;
    in->arva_new = is_new;
    if (r->signals_resets)
        cl_reset_words(r, w->last_t, in);
}

/* Same plant command (the words the plant reads of an output), bit for bit. */
static int cl_same_command(const arva_es_output_t *a, const arva_es_output_t *b)
{
    return memcmp(&a->thrust_n, &b->thrust_n, sizeof a->thrust_n) == 0
        && memcmp(a->torque_nm, b->torque_nm, sizeof a->torque_nm) == 0;
}

int32_t cl_run(cl_run_t *r)
{
    cl_world_t w, e;                            /* the mission's world; the ES-only one once apart */
    arva_es_input_t in, es_in;
    arva_es_locate_tracks_t *loc = r->locate_state;  /* ~6 kB a track: the caller's, off the stack */
    arva_es_locate_estimate_t est;
    int have_est = 0;
    const int with_es = r->es_only && r->locate_every > 0;
    int es_ticking = 0;                         /* e.state ticks on its own inputs (from the first estimate) */
    int apart = 0;                              /* the ES-only vehicle flies its own plant */
    int m_on = 1, e_on = with_es;
    int32_t m_ticks = r->n_ticks;

    r->aborted = CL_ABORT_NONE;
    r->es_aborted = CL_ABORT_NONE;
    r->es_ticks = with_es ? r->n_ticks : 0;
    r->split_tick = -1;
    r->n_estimates = 0;
    r->locate_calls = 0;
    r->first_sample_tick = -1;
    memset(&est, 0, sizeof est);
    if (r->locate_every > 0)
        arva_es_locate_tracks_init(loc);
    memcpy(w.x, r->x0, sizeof w.x);
    memcpy(w.meas, r->meas0, sizeof w.meas);
    w.have_last = 0;
    w.last_t = 0.0;
    w.sample = 0;
    w.sensor_held = NAN;
    w.delivered_held = NAN;
    arva_es_init(&w.state);
    memset(&in, 0, sizeof in);
    memset(&es_in, 0, sizeof es_in);
    memcpy(&e, &w, sizeof e);

    for (int32_t k = 0; k < r->n_ticks && (m_on || e_on); ++k) {
        double um[4], ue[4];
        int32_t am = CL_ABORT_NONE, ae = CL_ABORT_NONE;
        if (m_on) {
            arva_es_output_t *out = &r->outputs[k];
            memcpy(&r->true_state[(size_t)k * CL_N_MEAS], w.meas, sizeof w.meas);
            cl_sense(r, &w, k, &in);
            if (r->locate_every > 0)
                cl_locate_fill(&in, &est, have_est);
            if (e_on && !apart) {                /* one vehicle: the ES-only controller on its inputs */
                if (have_est && !es_ticking) {   /* identical inputs so far: identical state */
                    memcpy(&e.state, &w.state, sizeof e.state);
                    es_ticking = 1;
                }
                cl_es_only_input(&es_in, &in);
                if (es_ticking)
                    arva_es_tick(&e.state, &es_in, &r->es_outputs[k]);
            }
            arva_es_tick(&w.state, &in, out);
            r->inputs[k] = in;
            if (e_on && !apart) {
                memcpy(&r->es_true_state[(size_t)k * CL_N_MEAS], w.meas, sizeof w.meas);
                r->es_inputs[k] = es_in;
                if (!es_ticking)
                    r->es_outputs[k] = *out;
                else if (!cl_same_command(&r->es_outputs[k], out)) {
                    arva_es_state_t s;          /* the vehicles part here: e takes w's world */
                    memcpy(&s, &e.state, sizeof s);
                    memcpy(&e, &w, sizeof e);
                    memcpy(&e.state, &s, sizeof s);
                    apart = 1;
                    r->split_tick = k;
                }
            }
            if (r->locate_every > 0)
                cl_locate_after_tick(r, loc, &est, &have_est, k, &in, out);
            am = cl_command(r, &w, out, um);
        }
        if (apart && e_on) {
            if (k > r->split_tick) {
                memcpy(&r->es_true_state[(size_t)k * CL_N_MEAS], e.meas, sizeof e.meas);
                cl_sense(r, &e, k, &es_in);
                arva_es_tick(&e.state, &es_in, &r->es_outputs[k]);
                r->es_inputs[k] = es_in;
            }
            ae = cl_command(r, &e, &r->es_outputs[k], ue);
        } else if (e_on) {
            ae = am;                             /* one vehicle, one command */
        }
        if (m_on && am != CL_ABORT_NONE) {
            m_on = 0;
            r->aborted = am;
            m_ticks = k + 1;
        }
        if (e_on && ae != CL_ABORT_NONE) {
            e_on = 0;
            r->es_aborted = ae;
            r->es_ticks = k + 1;
        }
        if (m_on && e_on && apart)
            cl_plant_two(r, &w, um, &e, ue);
        else if (m_on)
            cl_plant(r, &w, um);
        else if (e_on)
            cl_plant(r, &e, ue);
    }
    return m_ticks;
}
