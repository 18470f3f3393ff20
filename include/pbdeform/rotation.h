// Rotational part of a deformation: Müller, Bender, Chentanez, Macklin 2016, "A Robust
// Method to Extract the Rotational Part of Deformations". Used for the particle frames of
// the skin; branch-free per iteration, warm-started from the previous frame, and it never
// flips to a reflection under inversion (it only ever rotates q).
#pragma once

#include <cstddef>
#include <span>

#include "pbdeform/math.h"

namespace pbdeform {

// Refines q (the warm start, and the result) towards the rotation R that maximises
// tr(R^T A). Each iteration: omega = (sum_c R_c x A_c) / (|sum_c R_c . A_c| + 1e-9) over the
// columns c; stop when |omega| < 1e-9; else q = dq(omega) * q, normalised.
// dq is the Cayley quaternion (1, omega / 2), a trig-free step of angle 2 atan(|omega| / 2):
// the same as the paper's exp map to third order, so the fixed points and the convergence
// near them are unchanged, and large steps saturate below pi instead of wrapping around.
// A NaN in A leaves q as it was.
void extract_rotation(const Mat3& A, Quat& q, int max_iterations);

// The same for many matrices at once (q[i] refined against A[i]); laid out so the compiler
// runs several particles per SIMD register. Gives bit-identical results to calling
// extract_rotation on each element. A.size() must equal q.size().
void extract_rotations(std::span<const Mat3> A, std::span<Quat> q, int max_iterations);

// Normalised quaternion of a matrix (Shepperd's method on A scaled to unit Frobenius
// norm / sqrt(3), so that the result does not depend on the scale of A). Exact for rotation
// matrices, an approximation of the rotational part for others: the cold start for
// extract_rotation. Never NaN: the zero matrix or a non-finite one gives the identity.
Quat quat_from_matrix(const Mat3& A);

// Angle in radians between the rotations of two unit quaternions, in [0, pi].
float rotation_angle_between(Quat a, Quat b);

}  // namespace pbdeform
