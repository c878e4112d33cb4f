#pragma once

#include <Eigen/Core>

#include "transfer/fap.hpp"

namespace guise::transfer {

/// \brief The mapping R between the user's and the avatar's basis coefficients.
using Mapping = Eigen::Matrix<float, kBasisModes, kBasisModes>;

/// \brief Solves eq. 9, min_R alpha ||R - I||^2 + (1 - alpha) sum_e ||R p_e - q_e||^2, in
/// closed form: R = (alpha I + (1-alpha) Q P^T)(alpha I + (1-alpha) P P^T)^-1.
///
/// alpha = 1 gives R = I; alpha = 0 gives the truncated-SVD solution of eq. 13-15,
/// R = Q P^T V~ S~^-1 U~^T over the non-zero singular values of P P^T. Columns of \p p and
/// \p q are p_e and q_e (eq. 10-11). For 0 < alpha, R v = v exactly for v orthogonal to
/// span(P). Deterministic.
///
/// \p max_gain > 0 bounds how much R may stretch or shrink any direction: its singular
/// values are clamped into [1 / max_gain, max_gain] (R = U S V^T rebuilt with the clamped
/// S; R is returned unchanged, bit for bit, when they already lie there). Pairs that
/// disagree (a recorded expression whose change points almost where a synthetic one does
/// but asks for a different answer) otherwise make R amplify by 40 or more along one
/// direction and annihilate another, so that talking outside the expressions tears the
/// avatar. 0: no bound (eq. 9 as written).
///
/// \p noise_floor > 0 (in the shape's units, mm) leaves out of the fit the directions in
/// which the pairs' user changes barely move: P's singular values below it (and above
/// 1e-4, which is null already). Along them a recorded pair shows the tracker's jitter,
/// not an expression, and R keeps v there (R v = v, as outside span(P)). R is unchanged,
/// bit for bit, when no singular value of P lies in [1e-4, noise_floor).
Mapping solve_mapping(const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& p,
                      const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& q, float alpha,
                      float max_gain = 0.f, float noise_floor = 0.f);

/// \brief solve_mapping() within each block of the basis (eq. 20: eyes, eyebrows,
/// mouth/jaw): R is block-diagonal like Phi, so an expression pair that moves the mouth
/// and the lids together cannot make the user's mouth move the avatar's lids. Each block
/// keeps the properties of solve_mapping() on its own rows, \p max_gain and
/// \p noise_floor included.
Mapping solve_mapping_by_block(const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& p,
                               const Eigen::Matrix<float, kBasisModes, Eigen::Dynamic>& q,
                               float alpha, float max_gain = 0.f, float noise_floor = 0.f);

}  // namespace guise::transfer
