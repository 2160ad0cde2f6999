#include "heli/controller/qp_file.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>

namespace heli {
namespace {

class Reader {
 public:
  explicit Reader(const std::string& path) : path_(path), in_(path) {
    if (!in_) throw std::runtime_error("cannot open QP file '" + path + "'");
  }

  // Next non-comment line split into its keyword and the rest.
  std::string next(std::istringstream& rest) {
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
    fail("unexpected end of file");
  }

  template <typename Vec>
  Vec numbers(const char* keyword, int count) {
    std::istringstream rest;
    const std::string got = next(rest);
    if (got != keyword) fail(std::string("expected '") + keyword + "', found '" + got + "'");
    Vec v(count);
    for (int i = 0; i < count; ++i)
      if (!(rest >> v(i))) fail(std::string("'") + keyword + "' needs " + std::to_string(count) + " numbers");
    return v;
  }

  Eigen::MatrixXd matrix(const char* keyword, int rows, int cols) {
    const Eigen::VectorXd v = numbers<Eigen::VectorXd>(keyword, rows * cols);
    return Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        v.data(), rows, cols);
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error(path_ + ":" + std::to_string(line_number_) + ": " + what);
  }

 private:
  std::string path_;
  std::ifstream in_;
  int line_number_ = 0;
};

}  // namespace

std::vector<QpRecord> read_qp_file(const std::string& path) {
  Reader reader(path);
  std::istringstream rest;
  if (reader.next(rest) != "heli_qp_v1") reader.fail("not a heli_qp_v1 file");
  std::string k1, k2, k3;
  int nv = 0, nc = 0, count = 0;
  rest >> k1 >> nv >> k2 >> nc >> k3 >> count;
  if (k1 != "nv" || k2 != "nc" || k3 != "count" || nv < 1 || nc < 0 || count < 0)
    reader.fail("header must be 'heli_qp_v1 nv <n> nc <n> count <n>'");
  std::vector<QpRecord> qps(count);
  for (QpRecord& qp : qps) {
    if (reader.next(rest) != "qp" || !(rest >> qp.index >> qp.set)) reader.fail("expected 'qp <index> <set>'");
    qp.xi = reader.numbers<Eigen::VectorXd>("xi", 6);
    qp.ysp = reader.numbers<Eigen::VectorXd>("ysp", 2);
    qp.uprev = reader.numbers<Eigen::VectorXd>("uprev", 2);
    qp.H = reader.matrix("H", nv, nv);
    qp.f = reader.numbers<Eigen::VectorXd>("f", nv);
    qp.A = reader.matrix("A", nc, nv);
    qp.lbA = reader.numbers<Eigen::VectorXd>("lbA", nc);
    qp.ubA = reader.numbers<Eigen::VectorXd>("ubA", nc);
    qp.lb = reader.numbers<Eigen::VectorXd>("lb", nv);
    qp.ub = reader.numbers<Eigen::VectorXd>("ub", nv);
    qp.x = reader.numbers<Eigen::VectorXd>("x", nv);
    qp.active = reader.numbers<Eigen::VectorXi>("active", nv + nc);
    qp.obj = reader.numbers<Eigen::VectorXd>("obj", 1)(0);
    if (reader.next(rest) != "end") reader.fail("expected 'end'");
  }
  return qps;
}

}  // namespace heli
