#include "heli/controller/qp_file.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "heli/controller/incremental_mpc.hpp"

namespace heli {
namespace {

// The largest QP of our MPC: 2 inputs x the longest control horizon, one row per u(k+j).
constexpr int kMaxVariables = kMaxDecisionVariables;
constexpr int kMaxRows = kMaxDecisionVariables;

class Reader {
 public:
  explicit Reader(const std::string& path) : path_(path), in_(path) {
    if (!in_) fail("cannot open the QP file");
  }

  // Next non-comment line split into its keyword and the rest; `expected` names what the file
  // should hold there, for the message when it ends instead.
  std::string next(std::istringstream& rest, const std::string& expected) {
    return next_or_fail(rest, "the file ends where " + expected + " should follow");
  }
  std::string next_or_fail(std::istringstream& rest, const std::string& at_end) {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_number_;
      if (line.empty() || line[0] == '#') continue;
      rest.clear();
      rest.str(line);
      std::string keyword;
      rest >> keyword;
      return keyword;
    }
    if (in_.bad()) fail("cannot read the QP file");
    fail(at_end);
  }

  // The line `keyword n_1 ... n_count`: exactly `count` finite numbers.
  template <typename Vec>
  Vec numbers(const char* keyword, int count) {
    std::istringstream rest;
    const std::string got = next(rest, std::string("'") + keyword + "'" + where_);
    if (got != keyword) fail(std::string("expected '") + keyword + "'" + where_ + ", found '" + got + "'");
    Vec v(count);
    std::string token;
    for (int i = 0; i < count; ++i) {
      if (!(rest >> token))
        fail(std::string("'") + keyword + "' has " + std::to_string(i) + " numbers, needs " + std::to_string(count));
      const std::string why = to_number(token, v(i));
      if (!why.empty())
        fail(std::string("'") + keyword + "' number " + std::to_string(i + 1) + " of " + std::to_string(count) +
             " is '" + token + "': " + why);
    }
    if (rest >> token) fail(std::string("'") + keyword + "' has more than " + std::to_string(count) + " numbers");
    return v;
  }

  Eigen::MatrixXd matrix(const char* keyword, int rows, int cols) {
    const Eigen::VectorXd v = numbers<Eigen::VectorXd>(keyword, rows * cols);
    return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        v.data(), rows, cols);
  }

  // Names the QP being read in later messages (" of qp 3").
  void in_qp(int index) { where_ = " of qp " + std::to_string(index); }
  bool at_end() {
    std::string line;
    while (std::getline(in_, line)) {
      ++line_number_;
      if (!line.empty() && line[0] != '#') return false;
    }
    return true;
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw QpFileError(path_ + (line_number_ > 0 ? ":" + std::to_string(line_number_) : "") + ": " + what);
  }

 private:
  static std::string to_number(const std::string& token, double& out) {
    errno = 0;
    char* end = nullptr;
    out = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0') return "not a number";
    if (!std::isfinite(out) || errno == ERANGE) return "not a finite number";
    return "";
  }
  template <typename Scalar>
  static std::string to_number(const std::string& token, Scalar& out) {  // integer vectors
    double x = 0;
    const std::string why = to_number(token, x);
    if (!why.empty()) return why;
    if (x != std::floor(x)) return "not an integer";
    out = Scalar(x);
    return "";
  }

  std::string path_;
  std::ifstream in_;
  int line_number_ = 0;
  std::string where_;
};

}  // namespace

std::vector<QpRecord> read_qp_file(const std::string& path) {
  Reader reader(path);
  std::istringstream rest;
  if (reader.next(rest, "the header 'heli_qp_v1 nv <n> nc <n> count <n>'") != "heli_qp_v1")
    reader.fail("not a heli_qp_v1 file (the first line must be 'heli_qp_v1 nv <n> nc <n> count <n>')");
  std::string k1, k2, k3, extra;
  long nv = 0, nc = 0, count = 0;
  if (!(rest >> k1 >> nv >> k2 >> nc >> k3 >> count) || k1 != "nv" || k2 != "nc" || k3 != "count" || (rest >> extra))
    reader.fail("header must be 'heli_qp_v1 nv <n> nc <n> count <n>'");
  if (nv < 1 || nv > kMaxVariables)
    reader.fail("nv " + std::to_string(nv) + ": must be in [1, " + std::to_string(kMaxVariables) +
                "] (our MPC's largest QP: 2 inputs x a control horizon of at most 10)");
  if (nc < 0 || nc > kMaxRows) reader.fail("nc " + std::to_string(nc) + ": must be in [0, " + std::to_string(kMaxRows) + "]");
  if (count < 0) reader.fail("count " + std::to_string(count) + ": must be >= 0");
  // Read as they come, not allocated from the header: a wrong count is an error, not an allocation.
  std::vector<QpRecord> qps;
  for (long n = 0; n < count; ++n) {
    QpRecord qp;
    const std::string keyword = reader.next_or_fail(
        rest, "the file ends after " + std::to_string(n) + " QPs; the header announces " + std::to_string(count));
    if (keyword != "qp" || !(rest >> qp.index >> qp.set)) reader.fail("expected 'qp <index> <set>', found '" + keyword + "'");
    reader.in_qp(qp.index);
    qp.xi = reader.numbers<Eigen::VectorXd>("xi", 6);
    qp.ysp = reader.numbers<Eigen::VectorXd>("ysp", 2);
    qp.uprev = reader.numbers<Eigen::VectorXd>("uprev", 2);
    qp.H = reader.matrix("H", int(nv), int(nv));
    qp.f = reader.numbers<Eigen::VectorXd>("f", int(nv));
    qp.A = reader.matrix("A", int(nc), int(nv));
    qp.lbA = reader.numbers<Eigen::VectorXd>("lbA", int(nc));
    qp.ubA = reader.numbers<Eigen::VectorXd>("ubA", int(nc));
    qp.lb = reader.numbers<Eigen::VectorXd>("lb", int(nv));
    qp.ub = reader.numbers<Eigen::VectorXd>("ub", int(nv));
    qp.x = reader.numbers<Eigen::VectorXd>("x", int(nv));
    qp.active = reader.numbers<Eigen::VectorXi>("active", int(nv + nc));
    qp.obj = reader.numbers<Eigen::VectorXd>("obj", 1)(0);
    if (reader.next(rest, "'end' of qp " + std::to_string(qp.index)) != "end")
      reader.fail("expected 'end' of qp " + std::to_string(qp.index));
    qps.push_back(std::move(qp));
  }
  if (!reader.at_end()) reader.fail("more than the " + std::to_string(count) + " QPs the header announces");
  return qps;
}

}  // namespace heli
