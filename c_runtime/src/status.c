#include "feasctrl.h"

/* Indexed by status; the message says what happened and what the torque is. */
static const char *const warnings[] = {
    "ok",
    "the QP (19) within the slew-rate rows is empty (width < 0, or the rate rows keep u from its set): mu from the CLF-relaxed QP, torques within bounds",
    "the QP solver stopped inaccurate (iteration cap): mu unpolished, torques clamped to bounds",
    "the decoupling matrix A_io is ill-conditioned: result less accurate",
    "the width LP hit its pivot cap or failed its check: width is a bound",
    "the torque left its bounds by more than rounding and was clamped",
    "the guard fired but the reset could not bring the width above omega*: alpha kept, or the new alpha if it widened the set",
    "torque bounds and contact rows contradict: the contact rows gave way, the foot would tip",
    "the soft CLF row gave way although the QP (19) is feasible: mu misses the V-rate bound (17) by info.delta, V may rise",
};

static const char *const errors[] = {
    "a required pointer is NULL",
    "the context is not initialised (feasctrl_init has not succeeded)",
    "the context is corrupted (guard words or parameters damaged); torques are zero",
    "invalid configuration (alpha0 not finite, omega* negative or infinite, or enable_reset not 0/1)",
    "invalid state x (NaN, Inf or absurd magnitude): safe torque returned",
    "invalid time t (NaN, Inf or outside [0, t_max]): safe torque returned",
    "the decoupling matrix A_io is singular: safe torque returned",
    "the QP gave no usable solution: safe torque returned",
};

const char *feasctrl_status_message(int status) {
    if (status >= 0 && status < FEASCTRL_WARN_LAST) return warnings[status];
    if (status < 0 && status > FEASCTRL_ERR_LAST) return errors[-status - 1];
    return "unknown status code";
}
