// A dense dual active-set QP solver (Goldfarb & Idnani, Math. Programming 27, 1983) for the
// condensed MPC problem of eq (24), written for its class: a few tens of unknowns, a constant
// positive definite H, simple bounds plus two-sided rows of a constant matrix A:
//
//     minimize   0.5 x'Hx + f'x
//     subject to lb <= x <= ub,   lbA <= A x <= ubA
//
// Only f and the four bound vectors change between solves. The dual method needs no feasible
// starting point, reports infeasibility as a status, and every iterate is dual feasible, so a
// solve ends exactly when the most violated constraint is within `feasibility_tolerance`: the
// result then satisfies the KKT conditions (stationarity to rounding, multipliers >= 0, primal
// violation <= tolerance * max(1, |bound|)).
//
// Everything constant is computed once, in the space of the constraint normals n_i (the unit
// vectors of the bounds and the rows of A), as DAQP does (Arnström et al., IEEE TAC 2022):
// w_i = H^-1 n_i and the Gram matrix G_ij = n_i' H^-1 n_j. An iterate is x = x_u + sum_k l_k w_k
// (x_u = -H^-1 f, the unconstrained minimum, l the multipliers of the active set), so a step
// needs only G of the active set, factored as L D L' and updated, not recomputed, when a
// constraint is added or dropped: O(q^2) per step for q active constraints, plus O(n q) for x.
// When A is a cumulative sum (the MPC's u(k+j) rows), A x is a running sum.
//
// A solve returns at once when x_u is feasible (the common case in closed loop); otherwise it
// tries the previous solve's active set (one factorization and one solve for its multipliers,
// kept if they are >= 0, which makes it a valid dual-feasible start) and else starts from x_u.
//
// Fixed maximum sizes, no heap, no exceptions, no I/O: the firmware builds it.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace heli {

enum class QpStatus : std::uint8_t {
  optimal = 0,          // KKT conditions hold within the tolerance
  iteration_limit = 1,  // stopped before optimality; the point must not be used
  infeasible = 2,       // no point satisfies the constraints
  not_configured = 3,   // H was not positive definite or sizes were wrong
};

inline const char* to_string(QpStatus s) {
  switch (s) {
    case QpStatus::optimal: return "optimal";
    case QpStatus::iteration_limit: return "iteration_limit";
    case QpStatus::infeasible: return "infeasible";
    case QpStatus::not_configured: return "not_configured";
  }
  return "unknown";
}

struct QpSettings {
  double feasibility_tolerance = 1e-9;  // on constraint violation, relative to max(1, |bound|)
  int max_iterations = 200;             // adds + drops; hitting it is reported, never hidden
};

template <typename Scalar, int MaxVars, int MaxRows>
class DualActiveSetQp {
 public:
  static constexpr int kMaxNormals = MaxVars + MaxRows;
  static constexpr int kMaxConstraints = 2 * kMaxNormals;  // each side counted once
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, MaxVars,
                               MaxVars>;
  using RowMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor,
                                  MaxRows, MaxVars>;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1, 0, MaxVars, 1>;
  using RowVector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1, 0, MaxRows, 1>;

  // Factors H = L L' and forms w_i and G (in double, whatever Scalar is). Returns false (and
  // stays not_configured) if H is not positive definite or a size exceeds the compiled maximum.
  bool configure(const Matrix& H, const RowMatrix& A, const QpSettings& settings = {}) {
    configured_ = false;
    n_ = int(H.rows());
    rows_ = int(A.rows());
    if (n_ < 1 || n_ > MaxVars || H.cols() != n_ || rows_ > MaxRows || (rows_ > 0 && A.cols() != n_))
      return false;
    A_ = A;
    normals_ = n_ + rows_;
    double L[MaxVars][MaxVars];
    if (!cholesky(H, L)) return false;
    for (int j = 0; j < normals_; ++j) {
      double w[MaxVars] = {};
      for (int i = 0; i < n_; ++i) w[i] = normal(j, i);
      solve_cholesky(L, w);
      for (int i = 0; i < n_; ++i) W_[j][i] = Scalar(w[i]);
      for (int i = j; i < normals_; ++i) {  // G_ij = n_i' w_j, mirrored so G is exactly symmetric
        double g = 0;
        for (int k = 0; k < n_; ++k) g += normal(i, k) * w[k];
        G_[i][j] = G_[j][i] = Scalar(g);
      }
    }
    stride_ = cumulative_stride();
    settings_ = settings;
    tolerance_ = Scalar(settings.feasibility_tolerance);
    for (bool& flag : is_active_) flag = false;
    x_.resize(n_);
    active_count_ = 0;
    previous_count_ = 0;
    configured_ = true;
    return true;
  }

  // Solves for the given gradient and bounds; x() holds the minimiser when the status is optimal.
  QpStatus solve(const Vector& f, const Vector& lb, const Vector& ub, const RowVector& lbA,
                 const RowVector& ubA) {
    iterations_ = 0;
    if (!configured_ || f.size() != n_ || lb.size() != n_ || ub.size() != n_ ||
        lbA.size() != rows_ || ubA.size() != rows_)
      return status_ = QpStatus::not_configured;
    clear_active_set();
    if (!load_bounds(lb, ub, lbA, ubA)) return finish(QpStatus::infeasible);
    start_unconstrained(f);
    const int p = most_violated();
    if (p < 0) return finish(QpStatus::optimal);
    return finish(iterate(warm_start() ? most_violated() : p));
  }

  QpStatus status() const { return status_; }
  const Vector& x() const { return x_; }
  int iterations() const { return iterations_; }
  // 0.5 x'Hx + f'x = 0.5 f'x_u + 0.5 l'G_AA l for x = x_u + W_A l (no product with H needed).
  Scalar objective() const {
    Scalar quadratic = 0;
    for (int k = 0; k < active_count_; ++k) {
      const Scalar mu = sign_[k] * lambda_[k];
      const Scalar* g = G_[index_[k]];
      Scalar row = Scalar(0.5) * mu * g[index_[k]];
      for (int j = 0; j < k; ++j) row += sign_[j] * lambda_[j] * g[index_[j]];
      quadratic += mu * row;
    }
    return half_f_x_unconstrained_ + quadratic;
  }
  int variables() const { return n_; }
  int rows() const { return rows_; }

  // Active constraints of the last solve. Constraint c = 2*i + side, i < n for the bound of x_i,
  // i >= n for row i - n of A; side 0 = lower, 1 = upper.
  int active_count() const { return active_count_; }
  int active_constraint(int k) const { return active_[k]; }
  Scalar multiplier(int k) const { return lambda_[k]; }

 private:
  // Entry k of the normal n_i of the configured A, in double.
  double normal(int i, int k) const { return i < n_ ? double(i == k) : double(A_(i - n_, k)); }

  // H = L L' by coefficient loops (Eigen's LLT instantiates level-3 kernels that reference
  // malloc); false if H is not positive definite (or NaN).
  bool cholesky(const Matrix& H, double (&L)[MaxVars][MaxVars]) const {
    for (int j = 0; j < n_; ++j) {
      double s = double(H(j, j));
      for (int k = 0; k < j; ++k) s -= L[j][k] * L[j][k];
      if (!(s > 0)) return false;
      L[j][j] = std::sqrt(s);
      for (int i = j + 1; i < n_; ++i) {
        double t = double(H(i, j));
        for (int k = 0; k < j; ++k) t -= L[i][k] * L[j][k];
        L[i][j] = t / L[j][j];
      }
    }
    return true;
  }
  // w <- H^-1 w with H = L L'.
  void solve_cholesky(const double (&L)[MaxVars][MaxVars], double (&w)[MaxVars]) const {
    for (int i = 0; i < n_; ++i) {
      for (int k = 0; k < i; ++k) w[i] -= L[i][k] * w[k];
      w[i] /= L[i][i];
    }
    for (int i = n_ - 1; i >= 0; --i) {
      for (int k = i + 1; k < n_; ++k) w[i] -= L[k][i] * w[k];
      w[i] /= L[i][i];
    }
  }
  // s if row i of A is the sum of x_j over j <= i, j = i mod s (u(k+j) of s inputs), else 0.
  int cumulative_stride() const {
    if (rows_ != n_) return 0;
    int s = 1;
    while (s < n_ && A_(s, 0) == Scalar(0)) ++s;
    for (int i = 0; i < rows_; ++i)
      for (int j = 0; j < n_; ++j)
        if (A_(i, j) != Scalar(j <= i && (i - j) % s == 0)) return 0;
    return s;
  }

  // Constraint c is lower_i <= n_i' x (side 0) or n_i' x <= upper_i (side 1), i = c / 2. In the
  // iteration a constraint's normal is n_i with the sign of its side; G, w and the factors of the
  // active set are kept unsigned and the signs applied to scalars.
  static Scalar sign(int c) { return (c & 1) ? Scalar(-1) : Scalar(1); }
  // Slack of c; negative means violated.
  Scalar slack(int c) const {
    const int i = c >> 1;
    return (c & 1) ? upper_[i] - values_[i] : values_[i] - lower_[i];
  }
  Scalar tolerance(Scalar bound) const { return tolerance_ * std::max(Scalar(1), std::abs(bound)); }
  // Bounds of every normal, x's then A x's; false if some lower bound exceeds its upper one.
  bool load_bounds(const Vector& lb, const Vector& ub, const RowVector& lbA, const RowVector& ubA) {
    bool crossed = false;
    for (int i = 0; i < n_; ++i) {
      lower_[i] = lb(i);
      upper_[i] = ub(i);
      crossed |= lb(i) > ub(i);
    }
    for (int i = 0; i < rows_; ++i) {
      lower_[n_ + i] = lbA(i);
      upper_[n_ + i] = ubA(i);
      crossed |= lbA(i) > ubA(i);
    }
    return !crossed;
  }
  // values_ = n_i' x for every normal: x itself, then A x (a running sum per input if cumulative).
  void update_values() {
    for (int i = 0; i < n_; ++i) values_[i] = x_(i);
    Scalar* ax = values_ + n_;
    if (stride_ > 0) {
      for (int i = 0; i < rows_; ++i) ax[i] = i < stride_ ? x_(i) : ax[i - stride_] + x_(i);
      return;
    }
    for (int i = 0; i < rows_; ++i) ax[i] = A_.row(i).dot(x_);
  }

  // x = x_u = -H^-1 f (row i of H^-1 is w_i), with no active constraint.
  void start_unconstrained(const Vector& f) {
    Scalar half_fx = 0;
    for (int j = 0; j < n_; ++j) {
      Scalar s = 0;
      for (int i = 0; i < n_; ++i) s -= W_[j][i] * f(i);
      x_(j) = s;
      half_fx += Scalar(0.5) * f(j) * s;
    }
    half_f_x_unconstrained_ = half_fx;
    update_values();
  }
  void clear_active_set() {
    for (int k = 0; k < active_count_; ++k) is_active_[active_[k]] = false;
    active_count_ = 0;
  }

  // The most violated inactive constraint relative to its tolerance, or -1. A tolerance is formed
  // only for a bound that is crossed.
  int most_violated() const {
    int p = -1;
    Scalar worst = Scalar(0);
    for (int i = 0; i < normals_; ++i) {
      const Scalar v = values_[i];
      if (v < lower_[i])
        consider(2 * i, v - lower_[i], lower_[i], p, worst);
      else if (v > upper_[i])
        consider(2 * i + 1, upper_[i] - v, upper_[i], p, worst);
    }
    return p;
  }
  void consider(int c, Scalar slack, Scalar bound, int& p, Scalar& worst) const {
    const Scalar t = tolerance(bound);
    if (slack >= -t || is_active_[c]) return;
    if (slack / t < worst) {
      worst = slack / t;
      p = c;
    }
  }

  // Re-imposes the previous active set as equalities at x_u: factors its G, solves G l = -s for
  // the multipliers, and keeps the set only if they are all >= 0 (a dual-feasible start).
  // In unsigned terms, G_u m = -S s for m = S l (S the signs), and x = x_u + sum_k m_k w_k.
  bool warm_start() {
    for (int k = 0; k < previous_count_; ++k) {
      const int c = previous_[k];
      const Scalar curvature = forward_solve(c >> 1);
      if (!independent(c >> 1, curvature)) return reject_warm_start();
      append(c, curvature, Scalar(0));
    }
    if (active_count_ == 0) return false;
    for (int k = 0; k < active_count_; ++k) {
      Scalar s = -sign_[k] * slack(active_[k]);
      for (int j = 0; j < k; ++j) s -= L_[k][j] * y_[j];
      y_[k] = s;
      z_[k] = s / D_[k];
    }
    back_solve();
    for (int k = 0; k < active_count_; ++k)
      if (sign_[k] * r_[k] < Scalar(0)) return reject_warm_start();
    for (int k = 0; k < active_count_; ++k) {
      lambda_[k] = sign_[k] * r_[k];
      add_to_x(r_[k], index_[k]);
    }
    update_values();
    return true;
  }
  bool reject_warm_start() {
    clear_active_set();
    return false;
  }

  // y = L^-1 g and z = D^-1 y for g_k = n_{a_k}' H^-1 n_i (z is i's row of L once added);
  // returns the curvature of n_i in the null space of the active normals,
  // n_i' H^-1 n_i - g' G_AA^-1 g (= 0 when n_i depends on them).
  Scalar forward_solve(int i) {
    const Scalar* g = G_[i];
    Scalar curvature = g[i];
    for (int k = 0; k < active_count_; ++k) {
      Scalar s = g[index_[k]];
      for (int j = 0; j < k; ++j) s -= L_[k][j] * y_[j];
      y_[k] = s;
      z_[k] = s / D_[k];
      curvature -= s * z_[k];
    }
    return curvature;
  }
  // r = L'^-1 z: after forward_solve, r = G_AA^-1 g, the change of the active (unsigned)
  // multipliers per unit multiplier of n_i.
  void back_solve() {
    for (int k = 0; k < active_count_; ++k) r_[k] = z_[k];
    for (int j = active_count_ - 1; j > 0; --j)
      for (int k = 0; k < j; ++k) r_[k] -= L_[j][k] * r_[j];
  }
  bool independent(int i, Scalar curvature) const {
    return active_count_ < n_ && curvature > kDependencyTolerance * G_[i][i];
  }
  void add_to_x(Scalar a, int i) {
    const Scalar* w = W_[i];
    for (int j = 0; j < n_; ++j) x_(j) += a * w[j];
  }

  // From the most violated constraint p (-1: optimal).
  QpStatus iterate(int p) {
    for (; p >= 0; p = most_violated()) {
      const int i = p >> 1;
      const Scalar sp = sign(p);
      Scalar u_plus = 0;
      // Move until p is satisfied, dropping constraints that block the dual step. With signs, the
      // active multipliers change by -t s_p s_k r_k for a step t of p's.
      for (;;) {
        if (++iterations_ > settings_.max_iterations) return QpStatus::iteration_limit;
        const Scalar curvature = forward_solve(i);
        back_solve();
        const int q = active_count_;
        int blocking = -1;
        Scalar t_dual = kInfinity;
        for (int k = 0; k < q; ++k) {
          const Scalar rate = sp * sign_[k] * r_[k];
          if (rate > Scalar(0) && lambda_[k] / rate < t_dual) {
            t_dual = lambda_[k] / rate;
            blocking = k;
          }
        }
        const bool has_primal_step = independent(i, curvature);
        const Scalar t_primal = has_primal_step ? -slack(p) / curvature : kInfinity;
        const Scalar t = std::fmin(t_dual, t_primal);
        if (t == kInfinity) return QpStatus::infeasible;
        for (int k = 0; k < q; ++k) lambda_[k] -= t * sp * sign_[k] * r_[k];
        u_plus += t;
        if (has_primal_step) {  // x += t s_p (w_i - W_A r)
          const Scalar a = t * sp;
          add_to_x(a, i);
          for (int k = 0; k < q; ++k) add_to_x(-a * r_[k], index_[k]);
          update_values();
        }
        if (has_primal_step && t == t_primal) {
          append(p, curvature, u_plus);
          break;
        }
        drop(blocking);
      }
    }
    return QpStatus::optimal;
  }

  // Appends c to the active set; its row of L is z = D^-1 L^-1 g of forward_solve(c), its pivot
  // the curvature.
  void append(int c, Scalar curvature, Scalar multiplier) {
    const int q = active_count_;
    for (int j = 0; j < q; ++j) L_[q][j] = z_[j];
    D_[q] = curvature;
    active_[q] = c;
    index_[q] = c >> 1;
    sign_[q] = sign(c);
    lambda_[q] = multiplier;
    is_active_[c] = true;
    ++active_count_;
  }

  // Removes the k-th active constraint. Deleting row and column k of L D L' leaves the trailing
  // block as L22 D2 L22' + d_k l l' (l = column k of L below k): a rank-one update of its factors
  // (Gill, Golub, Murray & Saunders 1974, method C1; stable since d_k > 0), then L is compacted.
  void drop(int k) {
    const int q = active_count_;
    is_active_[active_[k]] = false;
    Scalar alpha = D_[k];
    for (int j = k + 1; j < q; ++j) {
      const Scalar p = L_[j][k];
      const Scalar d = D_[j] + alpha * p * p;
      const Scalar beta = p * alpha / d;
      alpha *= D_[j] / d;
      D_[j] = d;
      for (int i = j + 1; i < q; ++i) {
        L_[i][k] -= p * L_[i][j];
        L_[i][j] += beta * L_[i][k];
      }
    }
    for (int i = k + 1; i < q; ++i) {
      for (int j = 0; j < k; ++j) L_[i - 1][j] = L_[i][j];
      for (int j = k + 1; j < i; ++j) L_[i - 1][j - 1] = L_[i][j];
      D_[i - 1] = D_[i];
      active_[i - 1] = active_[i];
      index_[i - 1] = index_[i];
      sign_[i - 1] = sign_[i];
      lambda_[i - 1] = lambda_[i];
    }
    --active_count_;
  }

  QpStatus finish(QpStatus status) {
    status_ = status;
    previous_count_ = status == QpStatus::optimal ? active_count_ : 0;
    for (int k = 0; k < previous_count_; ++k) previous_[k] = active_[k];
    return status;
  }

  static constexpr Scalar kInfinity = std::numeric_limits<Scalar>::infinity();
  static constexpr Scalar kDependencyTolerance = std::numeric_limits<Scalar>::epsilon() * 100;

  bool configured_ = false;
  int n_ = 0, rows_ = 0, normals_ = 0;
  int stride_ = 0;  // of a cumulative-sum A, else 0
  QpSettings settings_;
  RowMatrix A_;
  Scalar W_[kMaxNormals][MaxVars] = {};      // row i: w_i = H^-1 n_i
  Scalar G_[kMaxNormals][kMaxNormals] = {};  // n_i' H^-1 n_j
  Scalar L_[MaxVars][MaxVars] = {}, D_[MaxVars] = {};  // unsigned G_AA = L D L', L unit lower
  Scalar y_[MaxVars] = {}, z_[MaxVars] = {}, r_[MaxVars] = {};
  Scalar tolerance_ = 0;
  Scalar lower_[kMaxNormals] = {}, upper_[kMaxNormals] = {}, values_[kMaxNormals] = {};
  Vector x_;
  Scalar half_f_x_unconstrained_ = 0;
  bool is_active_[kMaxConstraints] = {};
  int active_[MaxVars] = {}, index_[MaxVars] = {};  // constraint, its normal
  Scalar sign_[MaxVars] = {}, lambda_[MaxVars] = {};
  int active_count_ = 0;
  int previous_[MaxVars] = {};
  int previous_count_ = 0;
  int iterations_ = 0;
  QpStatus status_ = QpStatus::not_configured;
};

}  // namespace heli
