/* test_flight.c - shuttle_fly (sim/shuttle/flight.h): whole flights equal repeated
 * shuttle_rk4 steps, the batch layout is time-major, a vertical drop follows
 * its closed form (terminal speed sqrt(g L)), and bad input is refused without writing. */
#include <math.h>
#include <string.h>

#include "check.h"
#include "shuttle/flight.h"
#include "shuttle/shuttle.h"

#define N_STEPS 600
#define N_SH 2

static double P[(N_STEPS + 1) * N_SH * 3], V[(N_STEPS + 1) * N_SH * 3];

static void test_equals_rk4_steps(void)
{
    const double p0[N_SH * 3] = { -5.0, 0.5, 1.2, 0.0, 0.0, 0.0 };
    const double v0[N_SH * 3] = { 12.0, -1.0, 6.0, 0.0, 0.0, 0.0 };
    CHECK(shuttle_fly(9.81, 4.6, N_SH, p0, v0, 5e-4, N_STEPS, P, V) == 0, "fly");
    CHECK(memcmp(P, p0, sizeof p0) == 0 && memcmp(V, v0, sizeof v0) == 0, "row 0 is the start");
    shuttle_model m;
    shuttle_model_init(&m, 9.81, 4.6);
    for (int j = 0; j < N_SH; j++) {
        shuttle_state s;
        memcpy(s.p, p0 + 3 * j, sizeof s.p);
        memcpy(s.v, v0 + 3 * j, sizeof s.v);
        int same = 1;
        for (int k = 1; k <= N_STEPS; k++) {
            shuttle_rk4(&m, &s, 5e-4);
            const double *pk = P + (size_t)k * N_SH * 3 + 3 * j, *vk = V + (size_t)k * N_SH * 3 + 3 * j;
            same &= memcmp(pk, s.p, sizeof s.p) == 0 && memcmp(vk, s.v, sizeof s.v) == 0;
        }
        CHECK(same, "shuttle %d: every row bit-identical to shuttle_rk4", j);
    }
}

static void test_terminal_speed(void)
{
    /* Free fall from rest has the closed form v = -U tanh(g t / U),
     * z = -(U^2/g) ln cosh(g t / U), U = sqrt(g L) the terminal speed. */
    static double Pd[6001 * 3], Vd[6001 * 3];
    const double z[3] = { 0, 0, 0 }, g = 9.81, L = 4.6, U = sqrt(g * L), t = 3.0;
    CHECK(shuttle_fly(g, L, 1, z, z, 5e-4, 6000, Pd, Vd) == 0, "drop");
    CHECK_NEAR(Vd[6000 * 3 + 2], -U * tanh(g * t / U), 1e-9, "fall speed at 3 s");
    CHECK_NEAR(Pd[6000 * 3 + 2], -(U * U / g) * log(cosh(g * t / U)), 1e-9, "fall height at 3 s");
    CHECK(Vd[6000 * 3 + 2] > -U, "never beyond the terminal speed");
}

static void test_refuses_bad_input(void)
{
    const double p0[3] = { 0, 0, 0 }, v0[3] = { 1, 0, 0 }, bad[3] = { NAN, 0, 0 };
    P[0] = 42.0;
    CHECK(shuttle_fly(9.81, 0.0, 1, p0, v0, 5e-4, 10, P, V) == -1, "aero_length 0");
    CHECK(shuttle_fly(9.81, 4.6, 1, p0, v0, 0.0, 10, P, V) == -1, "h 0");
    CHECK(shuttle_fly(9.81, 4.6, 1, p0, bad, 5e-4, 10, P, V) == -1, "NaN velocity");
    CHECK(shuttle_fly(INFINITY, 4.6, 1, p0, v0, 5e-4, 10, P, V) == -1, "inf gravity");
    CHECK(shuttle_fly(9.81, 4.6, 1, NULL, v0, 5e-4, 10, P, V) == -1, "NULL p0");
    CHECK(P[0] == 42.0, "nothing written on refusal");
}

int main(void)
{
    test_equals_rk4_steps();
    test_terminal_speed();
    test_refuses_bad_input();
    return check_summary("test_flight");
}
