// SPDX-License-Identifier: MIT
// kdl_dyn.cpp - the thin C++ wrapper of KDL behind rt_ctrl/core/kdl_dyn.h.
#include "core/kdl_dyn.h"

#include <cmath>
#include <cstdio>
#include <new>

#include <kdl/chain.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/jntarray.hpp>

struct kdl_dyn {
    // The solvers keep a reference to the chain: it must live as long as they do
    // (docs/references.md, KDL), hence both are members and the chain is declared first.
    KDL::Chain chain;
    KDL::ChainIdSolver_RNE rne_grav;     // with gravity
    KDL::ChainIdSolver_RNE rne_nograv;   // without: feedforward terms alone
    KDL::JntArray q, qd, qdd, zero, tau;
    KDL::Wrenches f_ext;

    kdl_dyn(const KDL::Chain &c, const KDL::Vector &grav)
        : chain(c), rne_grav(chain, grav), rne_nograv(chain, KDL::Vector::Zero()),
          q(WAM_DOF), qd(WAM_DOF), qdd(WAM_DOF), zero(WAM_DOF), tau(WAM_DOF),
          f_ext(chain.getNrOfSegments(), KDL::Wrench::Zero()) {}
};

static KDL::RigidBodyInertia inertia_of(double m, const double com[3], const double I[6])
{
    // KDL's RotationalInertia order is (xx, yy, zz, xy, xz, yz), about the COM.
    return KDL::RigidBodyInertia(m, KDL::Vector(com[0], com[1], com[2]),
                                 KDL::RotationalInertia(I[0], I[1], I[2], I[3], I[4], I[5]));
}

extern "C" kdl_dyn *kdl_dyn_create(const wam_robot_params *r, const wam_tool_params *tool,
                                   char *err, size_t n)
{
    try {
        KDL::Chain chain;
        for (int i = 0; i < WAM_DOF; i++) {
            KDL::RigidBodyInertia I = inertia_of(r->link_mass[i], r->link_com[i],
                                                 r->link_inertia[i]);
            if (i == WAM_DOF - 1 && tool && tool->present)
                I = I + inertia_of(tool->mass, tool->com, tool->inertia);
            // Standard DH: T = Rz(q + theta) Tz(d) Tx(a) Rx(alpha) == KDL::Frame::DH.
            chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::RotZ),
                                          KDL::Frame::DH(r->dh_a[i], r->dh_alpha[i],
                                                         r->dh_d[i], r->dh_theta[i]),
                                          I));
        }
        // World gravity in the base frame: rotate by −base_yaw about z.
        double c = std::cos(r->base_yaw), s = std::sin(r->base_yaw);
        KDL::Vector g(c * r->gravity[0] + s * r->gravity[1],
                      -s * r->gravity[0] + c * r->gravity[1], r->gravity[2]);
        kdl_dyn *d = new kdl_dyn(chain, g);
        if (d->chain.getNrOfJoints() != WAM_DOF) {
            std::snprintf(err, n, "kdl_dyn: chain has %u joints, expected %d",
                          d->chain.getNrOfJoints(), WAM_DOF);
            delete d;
            return nullptr;
        }
        d->zero.data.setZero();
        return d;
    } catch (const std::exception &e) {
        std::snprintf(err, n, "kdl_dyn: %s", e.what());
        return nullptr;
    }
}

extern "C" void kdl_dyn_destroy(kdl_dyn *d) { delete d; }

extern "C" int kdl_dyn_gravity(kdl_dyn *d, const double q[WAM_DOF], double tau[WAM_DOF])
{
    for (int j = 0; j < WAM_DOF; j++) d->q(j) = q[j];
    if (d->rne_grav.CartToJnt(d->q, d->zero, d->zero, d->f_ext, d->tau) < 0) return -1;
    for (int j = 0; j < WAM_DOF; j++) tau[j] = d->tau(j);
    return 0;
}

extern "C" int kdl_dyn_inverse(kdl_dyn *d, const double q[WAM_DOF], const double qd[WAM_DOF],
                               const double qdd[WAM_DOF], int with_gravity, double tau[WAM_DOF])
{
    for (int j = 0; j < WAM_DOF; j++) { d->q(j) = q[j]; d->qd(j) = qd[j]; d->qdd(j) = qdd[j]; }
    KDL::ChainIdSolver_RNE &s = with_gravity ? d->rne_grav : d->rne_nograv;
    if (s.CartToJnt(d->q, d->qd, d->qdd, d->f_ext, d->tau) < 0) return -1;
    for (int j = 0; j < WAM_DOF; j++) tau[j] = d->tau(j);
    return 0;
}
