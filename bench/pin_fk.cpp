// Pinocchio's C++ forward kinematics on the benchmark's poses (bench/run.sh builds it with
// g++ -O3 -march=native against the headers of the `pin` wheel).
//
//   pin_fk MODEL.txt POSES.f64 SIZES OUT.json
//
// MODEL.txt (bench/model.py, write_pinocchio_text): dof, then per joint its placement in the
// previous joint's frame (R row-major, p, mm), then the tip point in the last joint's frame.
// Each pose is pinocchio::forwardKinematics followed by oMi[last].act(tip): the call a C++
// user makes for the position of a point on the last body. Pinocchio has no batch call, so
// a batch is the loop over the poses.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct Arm {
  pinocchio::Model model;
  pinocchio::JointIndex last = 0;
  Eigen::Vector3d tip_mm;
};

bool read_arm(const std::string& path, Arm& arm, std::string& error) {
  std::ifstream in(path);
  int dof = 0;
  if (!(in >> dof) || dof < 1) {
    error = path + ": no joint count";
    return false;
  }
  pinocchio::JointIndex parent = 0;
  for (int k = 0; k < dof; ++k) {
    Eigen::Matrix3d r;
    Eigen::Vector3d p;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) in >> r(i, j);
    for (int i = 0; i < 3; ++i) in >> p(i);
    if (!in) {
      error = path + ": joint " + std::to_string(k + 1) + " incomplete";
      return false;
    }
    parent = arm.model.addJoint(parent, pinocchio::JointModelRZ(), pinocchio::SE3(r, p),
                                "joint" + std::to_string(k + 1));
  }
  for (int i = 0; i < 3; ++i) in >> arm.tip_mm(i);
  if (!in) {
    error = path + ": no tip point";
    return false;
  }
  arm.last = parent;
  return true;
}

bool read_poses(const std::string& path, int dof, std::vector<double>& q_rad, std::string& error) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) {
    error = path + ": cannot open";
    return false;
  }
  const std::streamsize bytes = in.tellg();
  if (bytes % (8 * dof) != 0) {
    error = path + ": not a whole number of poses";
    return false;
  }
  q_rad.resize(static_cast<size_t>(bytes / 8));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(q_rad.data()), bytes);  // little-endian x86-64
  return static_cast<bool>(in);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::cerr << "usage: pin_fk MODEL.txt POSES.f64 SIZES OUT.json\n";
    return 2;
  }
  Arm arm;
  std::string error;
  std::vector<double> q_rad;
  if (!read_arm(argv[1], arm, error) || !read_poses(argv[2], arm.model.nq, q_rad, error)) {
    std::cerr << "pin_fk: error: " << error << "\n";
    return 1;
  }
  const int dof = arm.model.nq;
  const size_t n_all = q_rad.size() / dof;
  std::vector<size_t> sizes;
  {
    std::stringstream ss(argv[3]);
    std::string tok;
    while (std::getline(ss, tok, ','))
      sizes.push_back(std::min(n_all, static_cast<size_t>(std::stoull(tok))));
  }
  pinocchio::Data data(arm.model);
  std::vector<double> out_mm(3 * n_all);

  auto run = [&](size_t n) {
    for (size_t i = 0; i < n; ++i) {
      Eigen::Map<const Eigen::VectorXd> q(q_rad.data() + i * dof, dof);
      pinocchio::forwardKinematics(arm.model, data, q);
      const Eigen::Vector3d p = data.oMi[arm.last].act(arm.tip_mm);
      out_mm[3 * i] = p(0);
      out_mm[3 * i + 1] = p(1);
      out_mm[3 * i + 2] = p(2);
    }
  };

  std::ostringstream json;
  json.precision(17);
  json << "{\n  \"pinocchio_version\": \"" << PINOCCHIO_VERSION << "\",\n  \"dof\": " << dof
       << ",\n  \"batch\": [";
  for (size_t s = 0; s < sizes.size(); ++s) {
    const size_t n = sizes[s];
    double best = 1e300, total = 0.0;
    int reps = 0;
    while (reps < 3 || total < 0.3) {
      const auto t0 = std::chrono::steady_clock::now();
      run(n);
      const double dt = seconds_since(t0);
      best = std::min(best, dt);
      total += dt;
      ++reps;
    }
    json << (s ? ",\n" : "\n") << "    {\"poses\": " << n << ", \"one_core_s\": " << best
         << ", \"reps\": " << reps << "}";
  }
  run(std::min<size_t>(n_all, 16));
  json << "\n  ],\n  \"check_xyz_mm\": [";
  for (size_t i = 0; i < std::min<size_t>(n_all, 16); ++i)
    json << (i ? ", " : "") << "[" << out_mm[3 * i] << ", " << out_mm[3 * i + 1] << ", "
         << out_mm[3 * i + 2] << "]";
  json << "]\n}\n";
  std::ofstream(argv[4]) << json.str();
  return 0;
}
