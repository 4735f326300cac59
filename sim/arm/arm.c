/* SPDX-License-Identifier: MIT */
/* arm.c - WAM links and hinges in ODE (see arm.h).
 *
 * Construction: every body has its origin at its COM (ODE requires it) and the
 * axes of its DH frame, so the link table's inertia (about the COM, frame-i
 * axes) is the body inertia as is. ODE measures a hinge angle relative to the
 * pose at the time the axis is set and wraps it into (-pi, pi]. J5's range
 * (-4.76 .. 1.24 rad) does not fit in that interval around 0, so the chain is
 * built at the middle of every joint's range, q_mid: the ODE angle is then
 * q - q_mid, within +-(range/2) < pi for every joint, and ODE's own (implicit,
 * hence stiff and stable) hinge stops can enforce the mechanical limits. The
 * angle is still unwrapped step to step so that a reading never jumps by 2 pi.
 */
#include "arm/arm.h"
#include "arm/arm_dyn.h"

#include <math.h>
#include <ode/ode.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ---- ODE library initialisation --------------------------------------------
 * The one piece of process-wide state: ODE must be initialised once before any
 * world exists and closed after the last one is gone; several worlds (one per
 * thread) may coexist, so a locked reference count guards dInitODE2/dCloseODE. */
static pthread_mutex_t ode_lock = PTHREAD_MUTEX_INITIALIZER;
static int ode_users;

static int ode_acquire(void)
{
    int ok = 1;
    pthread_mutex_lock(&ode_lock);
    if (ode_users == 0) ok = dInitODE2(0) != 0;
    if (ok) ode_users++;
    pthread_mutex_unlock(&ode_lock);
    return ok ? 0 : -1;
}

static void ode_release(void)
{
    pthread_mutex_lock(&ode_lock);
    if (ode_users > 0 && --ode_users == 0) dCloseODE();
    pthread_mutex_unlock(&ode_lock);
}

/* ---- the ODE model ------------------------------------------------------------ */

struct wam_arm {
    int      ode_held;              /* this arm holds an ode_acquire reference */
    dWorldID world;
    dBodyID  body[WAM_DOF];         /* link i+1 */
    dJointID joint[WAM_DOF];        /* joint i+1: body[i] relative to body[i-1] (or world) */
    double   com[WAM_DOF][3];       /* body origin (COM) in its DH frame, m */
    double   q_mid[WAM_DOF];        /* joint angle at which the chain was built */
    double   ode_prev[WAM_DOF];     /* last raw ODE hinge angle */
    double   q_rel[WAM_DOF];        /* unwrapped q - q_mid */
    double   qd[WAM_DOF];
    double   damping[WAM_DOF];
    double   friction[WAM_DOF];
    double   anchor[WAM_DOF];       /* friction element's stick angle, like q_rel */
    double   inertia[WAM_DOF][3][3];/* body inertia about its COM, body axes */
    double   mass[WAM_DOF];
    wam_robot_params robot;
    /* Joint-space stepping ([sim] step = "reduced"): while no joint is at a stop,
     * (q_rel, qd) is the state and the ODE bodies are stale; on_ode marks the
     * steps that ODE takes (stop engaged), with the bodies synced first. */
    int      reduced;
    int      on_ode;
    double   lo[WAM_DOF], hi[WAM_DOF];  /* stops, like q_rel */
    arm_dyn_params dyn;
    arm_dyn_kin kin;                /* at the current q (valid when !on_ode) */
};

static double wrap_pi(double x)
{
    while (x > M_PI) x -= 2 * M_PI;
    while (x <= -M_PI) x += 2 * M_PI;
    return x;
}

static void set_body_pose(dBodyID b, const arm_frame *f, const double com[3])
{
    double c[3];
    arm_frame_point(f, com, c);
    dMatrix3 R;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) R[i * 4 + j] = f->R[i][j];
        R[i * 4 + 3] = 0;
    }
    dBodySetPosition(b, c[0], c[1], c[2]);
    dBodySetRotation(b, R);
    dBodySetLinearVel(b, 0, 0, 0);
    dBodySetAngularVel(b, 0, 0, 0);
    dBodySetForce(b, 0, 0, 0);
    dBodySetTorque(b, 0, 0, 0);
}

static int err_out(char *err, size_t errlen, const char *msg)
{
    if (err && errlen) snprintf(err, errlen, "%s", msg);
    return -1;
}

void arm_destroy(wam_arm *a)
{
    if (!a) return;
    if (a->world) dWorldDestroy(a->world);   /* also destroys its bodies and joints */
    if (a->ode_held) ode_release();
    free(a);
}

wam_arm *arm_create(const wam_robot_params *r, const wam_tool_params *tool,
                    char *err, size_t errlen)
{
    wam_arm *a = calloc(1, sizeof *a);
    if (!a) { err_out(err, errlen, "arm_create: out of memory"); return NULL; }
    a->robot = *r;
    if (ode_acquire()) {
        err_out(err, errlen, "arm_create: dInitODE2 failed");
        arm_destroy(a);
        return NULL;
    }
    a->ode_held = 1;
    a->world = dWorldCreate();
    if (!a->world) { err_out(err, errlen, "arm_create: dWorldCreate failed"); arm_destroy(a); return NULL; }
    dWorldSetGravity(a->world, r->gravity[0], r->gravity[1], r->gravity[2]);
    /* Stiff joints: almost no constraint softness, strong drift correction. */
    dWorldSetERP(a->world, 0.9);
    dWorldSetCFM(a->world, 1e-10);
    dWorldSetAutoDisableFlag(a->world, 0);

    for (int i = 0; i < WAM_DOF; i++) {
        a->q_mid[i] = 0.5 * (r->pos_min[i] + r->pos_max[i]);
        a->lo[i] = r->pos_min[i] - a->q_mid[i];
        a->hi[i] = r->pos_max[i] - a->q_mid[i];
        a->damping[i] = r->sim_damping[i];
        a->friction[i] = r->sim_friction[i];
    }
    a->reduced = r->sim_step == WAM_SIM_STEP_REDUCED;
    for (int k = 0; k < 3; k++) a->dyn.gravity[k] = r->gravity[k];
    arm_frame f[WAM_DOF + 1];
    arm_fk(r, a->q_mid, f);

    for (int i = 0; i < WAM_DOF; i++) {
        const double *I = r->link_inertia[i];
        dMass m;
        dMassSetZero(&m);
        dMassSetParameters(&m, r->link_mass[i], 0, 0, 0, I[0], I[1], I[2], I[3], I[4], I[5]);
        /* Inertia about the COM; the body origin will be placed at the COM. */
        for (int k = 0; k < 3; k++) a->com[i][k] = r->link_com[i][k];
        if (i == WAM_DOF - 1 && tool && tool->present) {
            /* Rigid tool: merge its mass into link 7 about frame 7's origin,
             * then move the reference point to the combined COM. */
            const double *T = tool->inertia;
            dMassTranslate(&m, r->link_com[i][0], r->link_com[i][1], r->link_com[i][2]);
            dMass mt;
            dMassSetZero(&mt);
            dMassSetParameters(&mt, tool->mass, 0, 0, 0, T[0], T[1], T[2], T[3], T[4], T[5]);
            dMassTranslate(&mt, tool->com[0], tool->com[1], tool->com[2]);
            dMassAdd(&m, &mt);
            for (int k = 0; k < 3; k++) a->com[i][k] = m.c[k];
            dMassTranslate(&m, -m.c[0], -m.c[1], -m.c[2]);
            m.c[0] = m.c[1] = m.c[2] = 0;   /* remove rounding residue */
        }
        if (!dMassCheck(&m)) {
            char msg[96];
            snprintf(msg, sizeof msg, "arm_create: link %d mass/inertia rejected by ODE", i + 1);
            err_out(err, errlen, msg);
            arm_destroy(a);
            return NULL;
        }
        a->mass[i] = m.mass;
        for (int p = 0; p < 3; p++)
            for (int q = 0; q < 3; q++) a->inertia[i][p][q] = m.I[p * 4 + q];
        a->dyn.mass[i] = m.mass;
        memcpy(a->dyn.com[i], a->com[i], sizeof a->dyn.com[i]);
        memcpy(a->dyn.inertia[i], a->inertia[i], sizeof a->dyn.inertia[i]);
        a->body[i] = dBodyCreate(a->world);
        dBodySetMass(a->body[i], &m);
        set_body_pose(a->body[i], &f[i + 1], a->com[i]);
    }
    for (int i = 0; i < WAM_DOF; i++) {
        dJointID j = dJointCreateHinge(a->world, 0);
        a->joint[i] = j;
        /* body1 = child, body2 = parent: ODE's hinge angle and torque are then
         * the child's rotation / torque about the axis, i.e. +q_i. */
        dJointAttach(j, a->body[i], i == 0 ? 0 : a->body[i - 1]);
        const arm_frame *p = &f[i];    /* joint i+1 turns about z of frame i */
        dJointSetHingeAnchor(j, p->p[0], p->p[1], p->p[2]);
        dJointSetHingeAxis(j, p->R[0][2], p->R[1][2], p->R[2][2]);
        dJointSetHingeParam(j, dParamLoStop, a->lo[i]);
        dJointSetHingeParam(j, dParamHiStop, a->hi[i]);
        dJointSetHingeParam(j, dParamBounce, 0.0);
        dJointSetHingeParam(j, dParamStopERP, 0.9);
        dJointSetHingeParam(j, dParamStopCFM, 1e-10);
        /* No hinge motor: a friction motor (dParamVel 0, dParamFMax F) would
         * add seven bounded LCP rows and double the cost of dWorldStep;
         * friction is applied as a torque in arm_step instead. */
    }
    arm_reset(a, r->home_q);
    return a;
}

void arm_reset(wam_arm *a, const double q[WAM_DOF])
{
    arm_frame f[WAM_DOF + 1];
    arm_fk(&a->robot, q, f);
    for (int i = 0; i < WAM_DOF; i++) set_body_pose(a->body[i], &f[i + 1], a->com[i]);
    for (int i = 0; i < WAM_DOF; i++) {
        a->ode_prev[i] = dJointGetHingeAngle(a->joint[i]);
        /* Take the branch nearest to the requested q (ODE only knows it mod 2 pi). */
        double want = q[i] - a->q_mid[i];
        a->q_rel[i] = want + wrap_pi(a->ode_prev[i] - want);
        a->anchor[i] = a->q_rel[i];
        a->qd[i] = 0;
    }
    a->on_ode = !a->reduced;
    if (a->reduced) {
        double qa[WAM_DOF];
        arm_get_state(a, qa, NULL);
        arm_dyn_fk(&a->robot, &a->dyn, qa, &a->kin);
    }
}

/* Diagonal of the joint-space inertia matrix at the current pose:
 * M_ii = sum over links k >= i of m_k |z_i x (c_k - o_i)|^2 + z_i' I_k z_i,
 * the inertia that joint i would see with every other joint locked. */
static void joint_inertia_diag(const wam_arm *a, double M[WAM_DOF])
{
    for (int i = 0; i < WAM_DOF; i++) {
        dVector3 z, o;
        dJointGetHingeAxis(a->joint[i], z);
        dJointGetHingeAnchor(a->joint[i], o);
        double sum = 0;
        for (int k = i; k < WAM_DOF; k++) {
            const dReal *c = dBodyGetPosition(a->body[k]);
            const dReal *R = dBodyGetRotation(a->body[k]);
            double r[3] = { c[0] - o[0], c[1] - o[1], c[2] - o[2] };
            double x[3] = { z[1] * r[2] - z[2] * r[1], z[2] * r[0] - z[0] * r[2], z[0] * r[1] - z[1] * r[0] };
            double zb[3];   /* axis in body k's axes: R' z */
            for (int p = 0; p < 3; p++) zb[p] = R[0 * 4 + p] * z[0] + R[1 * 4 + p] * z[1] + R[2 * 4 + p] * z[2];
            double rot = 0;
            for (int p = 0; p < 3; p++)
                for (int q = 0; q < 3; q++) rot += zb[p] * a->inertia[k][p][q] * zb[q];
            sum += a->mass[k] * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) + rot;
        }
        M[i] = sum;
    }
}

/* Coulomb friction as an explicit stick-slip ("bristle", Dahl-like) element:
 * a spring from an anchor angle plus a damper, the sum capped at the friction
 * torque F; when the spring alone exceeds F the anchor slides along. Sliding
 * gives exactly -F sign(qd); sticking holds any torque below F with a
 * pre-sliding deflection below F/k (microradians here). Gains scale with the
 * joint's inertia M_ii so the explicit element stays far inside its stability
 * bound (k dt^2 / M = 0.1, c dt / M = 0.3, damping ratio ~0.5). An ODE hinge
 * motor (dParamVel 0, dParamFMax F) would do the same implicitly but adds seven
 * bounded LCP rows and doubles the cost of dWorldStep. */
#define FRICTION_STIFFNESS 0.1
#define FRICTION_DAMPING   0.3

static double friction_torque(wam_arm *a, int i, double M, double dt)
{
    double F = a->friction[i];
    if (!(F > 0)) return 0.0;
    double k = FRICTION_STIFFNESS * M / (dt * dt), c = FRICTION_DAMPING * M / dt;
    double spring = -k * (a->q_rel[i] - a->anchor[i]);
    if (spring > F) { spring = F; a->anchor[i] = a->q_rel[i] + F / k; }
    if (spring < -F) { spring = -F; a->anchor[i] = a->q_rel[i] - F / k; }
    double f = spring - c * a->qd[i];
    return f > F ? F : (f < -F ? -F : f);
}

/* Place the ODE bodies at the joint state (q_rel, qd): poses from FK, link
 * velocities from the joint rates, so that ODE continues from where the
 * joint-space steps left off. */
static void ode_sync_from_joints(wam_arm *a)
{
    for (int i = 0; i < WAM_DOF; i++) {
        dBodyID b = a->body[i];
        set_body_pose(b, &a->kin.f[i + 1], a->com[i]);
        double w[3] = { 0, 0, 0 }, v[3];
        for (int j = 0; j <= i; j++)
            for (int k = 0; k < 3; k++) w[k] += a->kin.f[j].R[k][2] * a->qd[j];
        arm_dyn_point_velocity(&a->kin, i + 1, a->qd, a->kin.c[i], v);
        dBodySetAngularVel(b, w[0], w[1], w[2]);
        dBodySetLinearVel(b, v[0], v[1], v[2]);
    }
    for (int i = 0; i < WAM_DOF; i++) a->ode_prev[i] = dJointGetHingeAngle(a->joint[i]);
}

static int at_stop(const wam_arm *a)
{
    for (int i = 0; i < WAM_DOF; i++)
        if (a->q_rel[i] <= a->lo[i] || a->q_rel[i] >= a->hi[i]) return 1;
    return 0;
}

/* One step through ODE with the joint torques t (applied, damping, friction). */
static int ode_step(wam_arm *a, const double t[WAM_DOF], double dt)
{
    for (int i = 0; i < WAM_DOF; i++) dJointAddHingeTorque(a->joint[i], t[i]);
    if (!dWorldStep(a->world, dt)) return -1;
    int ok = 1;
    for (int i = 0; i < WAM_DOF; i++) {
        double raw = dJointGetHingeAngle(a->joint[i]);
        a->q_rel[i] += wrap_pi(raw - a->ode_prev[i]);
        a->ode_prev[i] = raw;
        a->qd[i] = dJointGetHingeAngleRate(a->joint[i]);
        ok &= isfinite(a->q_rel[i]) && isfinite(a->qd[i]);
        const dReal *p = dBodyGetPosition(a->body[i]);
        ok &= isfinite(p[0]) && isfinite(p[1]) && isfinite(p[2]);
    }
    return ok ? 0 : -1;
}

/* The reference model: every step by dWorldStep ([sim] step = "ode"). */
static int step_ode_only(wam_arm *a, const double tau[WAM_DOF], double dt)
{
    double M[WAM_DOF], t[WAM_DOF];
    int any_friction = 0;
    for (int i = 0; i < WAM_DOF; i++) any_friction |= a->friction[i] > 0;
    if (any_friction) joint_inertia_diag(a, M);
    for (int i = 0; i < WAM_DOF; i++) {
        /* Viscous damping uses the last measured rate (explicit): b dt / I is
         * far below 1 for the configured values. */
        t[i] = tau[i] - a->damping[i] * a->qd[i];
        if (any_friction) t[i] += friction_torque(a, i, M[i], dt);
    }
    return ode_step(a, t, dt);
}

/* [sim] step = "reduced": the same semi-implicit Euler step as dWorldStep's
 * (qd from the accelerations at the start of the step, then q from the new qd),
 * in joint space: qdd = M(q)^-1 (tau - C qd - G). ODE's hinge stops act only
 * from a step that starts at or past a stop, so exactly those steps are handed
 * to ODE (bodies synced from the joint state); the joint space takes over again
 * after an ODE step that ends inside every stop. */
static int step_reduced(wam_arm *a, const double tau[WAM_DOF], double dt)
{
    if (!a->on_ode && at_stop(a)) {
        ode_sync_from_joints(a);
        a->on_ode = 1;
    }
    if (a->on_ode) {
        if (step_ode_only(a, tau, dt)) return -1;
        if (!at_stop(a)) {
            double q[WAM_DOF];
            arm_get_state(a, q, NULL);
            arm_dyn_fk(&a->robot, &a->dyn, q, &a->kin);
            a->on_ode = 0;
        }
        return 0;
    }
    double M[WAM_DOF][WAM_DOF], b[WAM_DOF], rhs[WAM_DOF], qdd[WAM_DOF];
    arm_dyn_terms(&a->dyn, &a->kin, a->qd, M, b);
    for (int i = 0; i < WAM_DOF; i++) {
        double t = tau[i] - a->damping[i] * a->qd[i];
        if (a->friction[i] > 0) t += friction_torque(a, i, M[i][i], dt);
        rhs[i] = t - b[i];
    }
    if (arm_dyn_solve(M, rhs, qdd)) return -1;
    int ok = 1;
    double q[WAM_DOF];
    for (int i = 0; i < WAM_DOF; i++) {
        a->qd[i] += dt * qdd[i];
        a->q_rel[i] += dt * a->qd[i];
        q[i] = a->q_mid[i] + a->q_rel[i];
        ok &= isfinite(a->q_rel[i]) && isfinite(a->qd[i]);
    }
    if (!ok) return -1;
    arm_dyn_fk(&a->robot, &a->dyn, q, &a->kin);
    return 0;
}

int arm_step(wam_arm *a, const double tau[WAM_DOF], double dt)
{
    return a->reduced ? step_reduced(a, tau, dt) : step_ode_only(a, tau, dt);
}

void arm_get_state(const wam_arm *a, double q[WAM_DOF], double qd[WAM_DOF])
{
    for (int i = 0; i < WAM_DOF; i++) {
        if (q) q[i] = a->q_mid[i] + a->q_rel[i];
        if (qd) qd[i] = a->qd[i];
    }
}

void arm_link_frame(const wam_arm *a, int link, arm_frame *f)
{
    if (!a->on_ode) { *f = a->kin.f[link]; return; }
    dBodyID b = a->body[link - 1];
    const dReal *R = dBodyGetRotation(b);
    const dReal *p = dBodyGetPosition(b);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) f->R[i][j] = R[i * 4 + j];
    double c[3];
    arm_frame_dir(f, a->com[link - 1], c);
    for (int i = 0; i < 3; i++) f->p[i] = p[i] - c[i];
}

void arm_point_velocity(const wam_arm *a, int link, const double pw[3], double v[3])
{
    if (!a->on_ode) { arm_dyn_point_velocity(&a->kin, link, a->qd, pw, v); return; }
    dVector3 out;
    dBodyGetPointVel(a->body[link - 1], pw[0], pw[1], pw[2], out);
    for (int i = 0; i < 3; i++) v[i] = out[i];
}
