// Times Pinocchio's C++ algorithms on a URDF at states written by the Rust
// side (`model/benches/dynamics.rs` with POINTFOOT_BENCH_SIDE_BY_SIDE set), with
// the same timing scheme as that side: every routine runs SAMPLES samples of
// ITERS calls cycling through the states, and the median per-call time of the
// samples is printed as `name<TAB>ns` lines on stdout.
//
// Usage: pinocchio_bench URDF STATES [r_foot l_foot]

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

namespace pin = pinocchio;
using Eigen::VectorXd;

namespace {

struct State {
  VectorXd q, v, a, tau;
};

// Keeps the compiler from discarding a result (same role as std::hint::black_box).
template <typename T>
inline void keep(const T &x) {
  asm volatile("" : : "g"(&x) : "memory");
}

std::vector<State> read_states(const std::string &path, int nq, int nv, double &dt) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open states file " + path);
  std::string magic;
  int n = 0, fnq = 0, fnv = 0;
  in >> magic >> n >> fnq >> fnv >> dt;
  if (!in || magic != "pointfoot-bench-states")
    throw std::runtime_error(path + ": not a states file (bad header)");
  if (fnq != nq || fnv != nv)
    throw std::runtime_error(path + ": states are for nq=" + std::to_string(fnq) + " nv=" +
                             std::to_string(fnv) + ", the URDF gives nq=" + std::to_string(nq) +
                             " nv=" + std::to_string(nv));
  std::vector<State> states(n);
  for (auto &s : states) {
    s.q.resize(nq);
    s.v.resize(nv);
    s.a.resize(nv);
    s.tau.resize(nv);
    for (int k = 0; k < nq; ++k) in >> s.q[k];
    for (int k = 0; k < nv; ++k) in >> s.v[k];
    for (int k = 0; k < nv; ++k) in >> s.a[k];
    for (int k = 0; k < nv; ++k) in >> s.tau[k];
  }
  if (!in) throw std::runtime_error(path + ": truncated states file");
  return states;
}

}  // namespace

int main(int argc, char **argv) {
  if (argc < 3) {
    std::cerr << "usage: " << argv[0] << " URDF STATES [RIGHT_FOOT LEFT_FOOT]\n";
    return 2;
  }
  try {
    const std::string right = argc > 3 ? argv[3] : "r_foot";
    const std::string left = argc > 4 ? argv[4] : "l_foot";
    const int samples = std::getenv("BENCH_SAMPLES") ? std::atoi(std::getenv("BENCH_SAMPLES")) : 301;

    pin::Model model;
    pin::urdf::buildModel(argv[1], pin::JointModelFreeFlyer(), model);
    pin::Data data(model);
    double dt = 0.0;
    const auto states = read_states(argv[2], model.nq, model.nv, dt);
    if (states.empty()) throw std::runtime_error("no states");
    for (const auto &name : {right, left})
      if (!model.existFrame(name)) throw std::runtime_error("no frame named " + name + " in the URDF");
    const auto fr = model.getFrameId(right), fl = model.getFrameId(left);

    // Scaled velocities for integrate (Pinocchio takes the displacement v*dt).
    std::vector<VectorXd> vdt;
    for (const auto &s : states) vdt.push_back(s.v * dt);
    pin::Data::Matrix6x jr = pin::Data::Matrix6x::Zero(6, model.nv);
    pin::Data::Matrix6x jl = pin::Data::Matrix6x::Zero(6, model.nv);
    VectorXd qout(model.nq);
    const VectorXd zero = VectorXd::Zero(model.nv);
    pin::Motion bias;

    // Checksum of the control tick at the first state; see tick_checksum in dynamics.rs.
    {
      const auto &s0 = states[0];
      pin::crba(model, data, s0.q);
      pin::nonLinearEffects(model, data, s0.q, s0.v);
      pin::computeJointJacobians(model, data, s0.q);
      pin::getFrameJacobian(model, data, fr, pin::LOCAL_WORLD_ALIGNED, jr);
      pin::getFrameJacobian(model, data, fl, pin::LOCAL_WORLD_ALIGNED, jl);
      pin::jacobianCenterOfMass(model, data, false);
      std::vector<double> values;
      for (int r = 0; r < model.nv; ++r)
        for (int c = r; c < model.nv; ++c) values.push_back(data.M(r, c));
      for (int k = 0; k < model.nv; ++k) values.push_back(data.nle[k]);
      for (const auto *m : {&jr, &jl})
        for (Eigen::Index k = 0; k < m->size(); ++k) values.push_back(m->data()[k]);
      for (Eigen::Index k = 0; k < data.Jcom.size(); ++k) values.push_back(data.Jcom.data()[k]);
      double sum = 0.0;
      for (size_t k = 0; k < values.size(); ++k) sum += values[k] * (1.0 + double(k % 97) * 0.01);
      std::printf("checksum\t%.15e\n", sum);
    }

    const size_t n = states.size();
    const size_t iters = 4 * n;
    auto time = [&](const char *name, const std::function<void(size_t)> &f) {
      for (size_t k = 0; k < iters; ++k) f(k % n);  // warm-up
      std::vector<double> per_call(samples);
      for (int s = 0; s < samples; ++s) {
        const auto t0 = std::chrono::steady_clock::now();
        for (size_t k = 0; k < iters; ++k) f(k % n);
        const auto t1 = std::chrono::steady_clock::now();
        per_call[s] = std::chrono::duration<double, std::nano>(t1 - t0).count() / double(iters);
      }
      std::nth_element(per_call.begin(), per_call.begin() + samples / 2, per_call.end());
      std::printf("%s\t%.1f\n", name, per_call[samples / 2]);
      std::fflush(stdout);
    };

    // Each entry computes what the Rust routine of the same name computes.
    time("rnea", [&](size_t i) { keep(pin::rnea(model, data, states[i].q, states[i].v, states[i].a)); });
    time("nonlinear_effects",
         [&](size_t i) { keep(pin::nonLinearEffects(model, data, states[i].q, states[i].v)); });
    time("gravity", [&](size_t i) { keep(pin::computeGeneralizedGravity(model, data, states[i].q)); });
    time("crba", [&](size_t i) { keep(pin::crba(model, data, states[i].q)); });
    time("aba", [&](size_t i) { keep(pin::aba(model, data, states[i].q, states[i].v, states[i].tau)); });
    time("minv", [&](size_t i) { keep(pin::computeMinverse(model, data, states[i].q)); });
    time("forward_kinematics", [&](size_t i) {
      pin::forwardKinematics(model, data, states[i].q);
      keep(data.oMi);
    });
    time("joint_jacobians+2_feet", [&](size_t i) {
      pin::computeJointJacobians(model, data, states[i].q);
      pin::getFrameJacobian(model, data, fr, pin::LOCAL_WORLD_ALIGNED, jr);
      pin::getFrameJacobian(model, data, fl, pin::LOCAL_WORLD_ALIGNED, jl);
      keep(jr);
      keep(jl);
    });
    time("com_jacobian", [&](size_t i) { keep(pin::jacobianCenterOfMass(model, data, states[i].q, false)); });
    time("frame_acceleration_bias", [&](size_t i) {
      pin::forwardKinematics(model, data, states[i].q, states[i].v, zero);
      bias = pin::getFrameClassicalAcceleration(model, data, fr, pin::LOCAL_WORLD_ALIGNED);
      keep(bias);
    });
    time("integrate", [&](size_t i) {
      pin::integrate(model, states[i].q, vdt[i], qout);
      keep(qout);
    });
    // The control tick, as separate calls: M, b+g, the foot Jacobians, the CoM Jacobian
    // (the data-only jacobianCenterOfMass reuses the joint Jacobians just computed).
    time("control_tick", [&](size_t i) {
      pin::crba(model, data, states[i].q);
      pin::nonLinearEffects(model, data, states[i].q, states[i].v);
      pin::computeJointJacobians(model, data, states[i].q);
      pin::getFrameJacobian(model, data, fr, pin::LOCAL_WORLD_ALIGNED, jr);
      pin::getFrameJacobian(model, data, fl, pin::LOCAL_WORLD_ALIGNED, jl);
      keep(pin::jacobianCenterOfMass(model, data, false));
      keep(jr);
      keep(jl);
    });
    // The same tick through Pinocchio's fused pass (which also computes more: CCRBA, energies).
    time("control_tick_all_terms", [&](size_t i) {
      pin::computeAllTerms(model, data, states[i].q, states[i].v);
      pin::getFrameJacobian(model, data, fr, pin::LOCAL_WORLD_ALIGNED, jr);
      pin::getFrameJacobian(model, data, fl, pin::LOCAL_WORLD_ALIGNED, jl);
      keep(data.M);
      keep(data.nle);
      keep(data.Jcom);
      keep(jr);
      keep(jl);
    });
  } catch (const std::exception &e) {
    std::cerr << "pinocchio_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
