// A dense dual active-set QP solver (Goldfarb & Idnani, Math. Programming 27, 1983) for the
// condensed MPC problem of eq (24), written for its class: a few tens of unknowns, a constant
// positive definite H factored once, simple bounds plus two-sided rows of a constant matrix A:
//
//     minimize   0.5 x'Hx + f'x
//     subject to lb <= x <= ub,   lbA <= A x <= ubA
//
// Only f and the four bound vectors change between solves. The dual method needs no feasible
// starting point, reports infeasibility as a status, and every iterate is dual feasible, so a
// solve ends exactly when the most violated constraint is within `feasibility_tolerance`: the
// result then satisfies the KKT conditions (stationarity to rounding, multipliers >= 0, primal
// violation <= tolerance * max(1, |bound|)). Each solve first tries the previous solve's active
// set (one equality-constrained step per constraint); if that set is not dual feasible it starts
// cold from the unconstrained minimum.
//
// Fixed maximum sizes, no heap after construction, no exceptions, no I/O: the firmware builds it.
// Products are coefficient-based (lazyProduct): faster than Eigen's blocked kernels at this size,
// and they never reach the general matrix product, which references malloc.
#pragma once

#include <Eigen/Dense>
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
  static constexpr int kMaxConstraints = 2 * (MaxVars + MaxRows);  // each side counted once
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, MaxVars,
                               MaxVars>;
  using RowMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor,
                                  MaxRows, MaxVars>;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1, 0, MaxVars, 1>;
  using RowVector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1, 0, MaxRows, 1>;

  // Factors H = L L' and keeps J0 = L^-T. Returns false (and stays not_configured) if H is not
  // positive definite or a size exceeds the compiled maximum.
  bool configure(const Matrix& H, const RowMatrix& A, const QpSettings& settings = {}) {
    configured_ = false;
    n_ = int(H.rows());
    rows_ = int(A.rows());
    if (n_ < 1 || n_ > MaxVars || H.cols() != n_ || rows_ > MaxRows || (rows_ > 0 && A.cols() != n_))
      return false;
    // Cholesky H = L L' and J0 = L^-T by coefficient loops: Eigen's LLT and a triangular solve
    // with a matrix right-hand side instantiate its level-3 kernels, which reference malloc.
    Matrix L = Matrix::Zero(n_, n_);
    for (int j = 0; j < n_; ++j) {
      Scalar s = H(j, j);
      for (int k = 0; k < j; ++k) s -= L(j, k) * L(j, k);
      if (!(s > Scalar(0))) return false;  // not positive definite (or NaN)
      L(j, j) = std::sqrt(s);
      for (int i = j + 1; i < n_; ++i) {
        Scalar t = H(i, j);
        for (int k = 0; k < j; ++k) t -= L(i, k) * L(j, k);
        L(i, j) = t / L(j, j);
      }
    }
    H_ = H;
    A_ = A;
    J0_ = Matrix::Zero(n_, n_);  // J0 = L^-T: row c of J0 is column c of L^-1
    for (int c = 0; c < n_; ++c) {
      J0_(c, c) = Scalar(1) / L(c, c);
      for (int i = c + 1; i < n_; ++i) {
        Scalar t = 0;
        for (int k = c; k < i; ++k) t += L(i, k) * J0_(c, k);
        J0_(c, i) = -t / L(i, i);
      }
    }
    H_inverse_ = J0_.lazyProduct(J0_.transpose());
    settings_ = settings;
    for (bool& flag : is_active_) flag = false;
    J_.resize(n_, n_);
    R_.resize(n_, n_);
    x_.resize(n_);
    d_.resize(n_);
    z_.resize(n_);
    r_.resize(n_);
    Ax_.resize(rows_);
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
    f_ = f;
    lb_ = lb;
    ub_ = ub;
    lbA_ = lbA;
    ubA_ = ubA;
    for (int i = 0; i < n_; ++i)
      if (lb(i) > ub(i)) return finish(QpStatus::infeasible);
    for (int i = 0; i < rows_; ++i)
      if (lbA(i) > ubA(i)) return finish(QpStatus::infeasible);
    load_bounds();
    if (!warm_start()) cold_start();
    return finish(iterate());
  }

  QpStatus status() const { return status_; }
  const Vector& x() const { return x_; }
  int iterations() const { return iterations_; }
  Scalar objective() const { return Scalar(0.5) * x_.dot(H_.lazyProduct(x_)) + f_.dot(x_); }
  int variables() const { return n_; }
  int rows() const { return rows_; }

  // Active constraints of the last solve. Constraint c = 2*i + side, i < n for the bound of x_i,
  // i >= n for row i - n of A; side 0 = lower, 1 = upper.
  int active_count() const { return active_count_; }
  int active_constraint(int k) const { return active_[k]; }
  Scalar multiplier(int k) const { return u_[k]; }

  // Largest violation of stationarity H x + f - sum(u_k n_k), for checking a solution.
  Scalar stationarity_residual() const {
    Vector g = H_.lazyProduct(x_) + f_;
    for (int k = 0; k < active_count_; ++k) {
      const int c = active_[k];
      const Scalar sign = (c & 1) ? Scalar(-1) : Scalar(1);
      const int i = c >> 1;
      if (i < n_)
        g(i) -= u_[k] * sign;
      else
        g -= u_[k] * sign * A_.row(i - n_).transpose();
    }
    return g.cwiseAbs().maxCoeff();
  }

 private:
  // n_c' x >= b_c is constraint c written as a lower bound; n_c' v for a vector v.
  Scalar normal_dot(int c, const Vector& v) const {
    const int i = c >> 1;
    const Scalar value = i < n_ ? v(i) : A_.row(i - n_).dot(v);
    return (c & 1) ? -value : value;
  }
  Scalar bound_of(int c) const {
    const int i = c >> 1;
    if (i < n_) return (c & 1) ? -ub_(i) : lb_(i);
    return (c & 1) ? -ubA_(i - n_) : lbA_(i - n_);
  }
  // Slack n_c' x - b_c; negative means violated.
  Scalar slack(int c) const {
    const int i = c >> 1;
    const Scalar value = i < n_ ? x_(i) : Ax_(i - n_);
    return ((c & 1) ? -value : value) - bound_[c];
  }
  // Bounds in lower form and their tolerances, once per solve.
  void load_bounds() {
    for (int c = 0; c < 2 * (n_ + rows_); ++c) {
      bound_[c] = bound_of(c);
      tolerance_[c] = Scalar(settings_.feasibility_tolerance) * std::max(Scalar(1), std::abs(bound_[c]));
    }
  }
  void update_row_products() {
    if (rows_ > 0) Ax_.noalias() = A_.lazyProduct(x_);
  }

  // The unconstrained minimum -H^-1 f with no active constraint. J is reset to J0 lazily: an
  // unconstrained solve, the common case in closed loop, never touches it.
  void cold_start() {
    for (int k = 0; k < active_count_; ++k) is_active_[active_[k]] = false;
    active_count_ = 0;
    j_is_reset_ = false;
    x_.noalias() = -H_inverse_.lazyProduct(f_);
    update_row_products();
  }

  // Re-imposes the previous active set as equalities; keeps it only if every multiplier is >= 0,
  // which makes the point a valid (dual feasible) start for the iteration.
  bool warm_start() {
    if (previous_count_ == 0) return false;
    cold_start();
    for (int k = 0; k < previous_count_; ++k) {
      const int c = previous_[k];
      step_directions(c);
      const Scalar curvature = normal_dot(c, z_);
      if (!(std::fabs(curvature) > kDependencyTolerance)) return false;
      const Scalar t = -slack(c) / curvature;
      x_ += t * z_;
      for (int j = 0; j < active_count_; ++j) u_[j] -= t * r_(j);
      update_row_products();
      if (!add_constraint(c)) return false;
      u_[active_count_ - 1] = t;
      // A negative multiplier rarely turns positive again: give up early, a cold start is cheap.
      for (int j = 0; j < active_count_; ++j)
        if (u_[j] < Scalar(0)) return false;
    }
    return true;
  }

  // d = J' n_c; z = J2 d2 (primal step in the null space of the active normals);
  // r = R^-1 d1 (change of the active multipliers). A bound's normal is +-e_i: d is a row of J.
  void step_directions(int c) {
    if (!j_is_reset_) {
      J_ = J0_;
      j_is_reset_ = true;
    }
    const int q = active_count_, i = c >> 1;
    const Scalar sign = (c & 1) ? Scalar(-1) : Scalar(1);
    if (i < n_)
      d_ = sign * J_.row(i).transpose();
    else
      d_.noalias() = sign * J_.transpose().lazyProduct(A_.row(i - n_).transpose());
    z_.noalias() = J_.rightCols(n_ - q).lazyProduct(d_.tail(n_ - q));
    if (q == 0) return;
    r_.head(q) = R_.topLeftCorner(q, q).template triangularView<Eigen::Upper>().solve(d_.head(q));
  }

  QpStatus iterate() {
    for (;;) {
      // Step 1: the most violated constraint, relative to its tolerance.
      int p = -1;
      Scalar worst = Scalar(0);
      for (int c = 0; c < 2 * (n_ + rows_); ++c) {
        const Scalar s = slack(c);
        if (s >= -tolerance_[c] || is_active_[c]) continue;
        const Scalar scaled = s / tolerance_[c];
        if (scaled < worst) {
          worst = scaled;
          p = c;
        }
      }
      if (p < 0) return QpStatus::optimal;
      Scalar u_plus = 0;
      // Step 2: move until p is satisfied, dropping constraints that block the dual step.
      for (;;) {
        if (++iterations_ > settings_.max_iterations) return QpStatus::iteration_limit;
        step_directions(p);
        const int q = active_count_;
        int blocking = -1;
        Scalar t_dual = kInfinity;
        for (int j = 0; j < q; ++j) {
          if (r_(j) > Scalar(0) && u_[j] / r_(j) < t_dual) {
            t_dual = u_[j] / r_(j);
            blocking = j;
          }
        }
        const bool has_primal_step = z_.cwiseAbs().maxCoeff() > kDependencyTolerance;
        const Scalar t_primal = has_primal_step ? -slack(p) / normal_dot(p, z_) : kInfinity;
        const Scalar t = std::fmin(t_dual, t_primal);
        if (t == kInfinity) return QpStatus::infeasible;
        for (int j = 0; j < q; ++j) u_[j] -= t * r_(j);
        u_plus += t;
        if (has_primal_step) {
          x_ += t * z_;
          update_row_products();
        }
        if (has_primal_step && t == t_primal) {
          if (!add_constraint(p)) return QpStatus::infeasible;
          u_[active_count_ - 1] = u_plus;
          break;
        }
        drop_constraint(blocking);
      }
    }
  }

  // Appends constraint c (its d = J'n must be current): Givens rotations zero d below row q,
  // applied to J's columns, and d's head becomes R's new column.
  bool add_constraint(int c) {
    const int q = active_count_;
    if (q >= n_) return false;
    for (int j = n_ - 1; j > q; --j) {
      Scalar cc, ss;
      if (!givens(d_(j - 1), d_(j), cc, ss)) continue;
      for (int k = 0; k < n_; ++k) {
        const Scalar a = J_(k, j - 1), b = J_(k, j);
        J_(k, j - 1) = cc * a + ss * b;
        J_(k, j) = -ss * a + cc * b;
      }
    }
    if (std::fabs(d_(q)) <= kDependencyTolerance) return false;  // n_c depends on the active set
    R_.col(q).head(q + 1) = d_.head(q + 1);
    active_[q] = c;
    is_active_[c] = true;
    ++active_count_;
    return true;
  }

  // Removes the k-th active constraint and re-triangularises R with Givens rotations on its rows
  // (the same rotations on J's columns keep J' N = [R; 0]).
  void drop_constraint(int k) {
    const int q = active_count_;
    is_active_[active_[k]] = false;
    for (int j = k; j < q - 1; ++j) {
      active_[j] = active_[j + 1];
      u_[j] = u_[j + 1];
      R_.col(j).head(q) = R_.col(j + 1).head(q);
    }
    --active_count_;
    for (int j = k; j < q - 1; ++j) {
      Scalar cc, ss;
      if (!givens(R_(j, j), R_(j + 1, j), cc, ss)) continue;
      for (int col = j + 1; col < q - 1; ++col) {
        const Scalar a = R_(j, col), b = R_(j + 1, col);
        R_(j, col) = cc * a + ss * b;
        R_(j + 1, col) = -ss * a + cc * b;
      }
      R_(j + 1, j) = 0;
      for (int row = 0; row < n_; ++row) {
        const Scalar a = J_(row, j), b = J_(row, j + 1);
        J_(row, j) = cc * a + ss * b;
        J_(row, j + 1) = -ss * a + cc * b;
      }
    }
  }

  // Rotation [cc ss; -ss cc] mapping (a, b) to (h, 0); false when b is already zero.
  static bool givens(Scalar& a, Scalar& b, Scalar& cc, Scalar& ss) {
    if (b == Scalar(0)) return false;
    const Scalar h = std::hypot(a, b);
    cc = a / h;
    ss = b / h;
    a = h;
    b = 0;
    return true;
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
  int n_ = 0, rows_ = 0;
  QpSettings settings_;
  Matrix H_, H_inverse_, J0_, J_, R_;
  bool j_is_reset_ = false;  // J_ == J0_ (J0 is copied only once a constraint is involved)
  Scalar bound_[kMaxConstraints] = {}, tolerance_[kMaxConstraints] = {};
  RowMatrix A_;
  Vector x_, d_, z_, r_, f_, lb_, ub_;
  RowVector Ax_, lbA_, ubA_;
  bool is_active_[kMaxConstraints] = {};
  int active_[MaxVars] = {};
  Scalar u_[MaxVars] = {};
  int active_count_ = 0;
  int previous_[MaxVars] = {};
  int previous_count_ = 0;
  int iterations_ = 0;
  QpStatus status_ = QpStatus::not_configured;
};

}  // namespace heli
