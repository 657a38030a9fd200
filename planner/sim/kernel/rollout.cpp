// Compiled closed-loop rollout: the C++ twin of planner.backends.PythonBackend (one run
// of the batch at a time), with the torque law of planner.controller.JtPDController
// .batch_torque and the stop rules of planner.backends._Watch / simulator.EarlyStop.
//
// Per controller tick k (zero-order hold, h = dt / substeps):
//   J, p, R  <- LOCAL_WORLD_ALIGNED frame Jacobian and placement (base frame if not world)
//   e        <- [p_d - p ; log3(R_d R^T)] on the task rows (rotation_error_batch's formula)
//   tau      <- J^T (Kp e - Kd J v) [+ G(q)] [- d (I - J^+ J) v]                (jtpd)
//   a        <- zdd_d + Kd (zd_d - J v) + Kp e                                    (osc)
//   tau      <- J^T Lambda (a - Jdot v + J M^-1 c) [+ G(q)],  Lambda = (J M^-1 J^T)^-1
//               or, redundant, M (J^+ (a - Jdot v) - k_n (I - J^+ J) v) + c [+ G(q)]
//   e_q      <- q_d (-) q (q_d - q, or pinocchio::difference when nq != nv)  (jpd, ctc)
//   tau      <- Kp e_q + Kd (qd_d - v) [+ G(q)]                                 (jpd)
//   tau      <- RNEA(q, v, qdd_d + Kd (qd_d - v) + Kp e_q)                      (ctc)
//   tau      <- f qd_ff + ((Kp e_q + I) + Kd (qd_d - v));                          (jtc)
//   I        <- clamp(I + (dt Ki) e_q, -i_clamp, i_clamp)   (the law's state, I = 0 at
//               tick 0, advanced once per tick with the command, on the measured state)
//   store q, v, tau and |e| over the position and the orientation rows (the error to the
//   goal once the reference has ended: the arrival test); end the run at the divergence /
//   early-stop tick exactly as _Watch
//   substeps x one step of h with tau held (planner.simulator.INTEGRATORS):
//     rk4:   the classical Runge-Kutta step of planner.backends.rk4_step, the same operations
//            in the same order (the forward dynamics at four stages)
//     euler: v <- v + h ABA(q, v, tau);  q <- q (+) h v
//     heun:  the two-stage trapezoidal Runge-Kutta step of planner.backends.heun_step
//   where q (+) dq is q + dq, or pinocchio::integrate when nq != nv, and the forward
//   dynamics is Pinocchio's ABA or, cheaper on short chains, M(q) and c(q, v) from
//   chain.hpp with a Cholesky solve (accel below); its first evaluation of a tick takes
//   the kinematics (and c, and under osc M) from the law, which computed them at that
//   state. The laws' kinematics, frame Jacobian, G(q), J_dot v and M(q) come from
//   chain.hpp too (one pass of forward kinematics per configuration).
// The reference arrives as its six chart coordinates per tick up to the end of the motion
// (held afterwards): p_d = z[0:3], R_d = exp3(z[3:6] - rho0) R0 (planner.task_space), and
// for osc its rates zd_d, zdd_d per tick, for jpd, ctc and jtc the joint reference q_d
// (nq), qd_d and (ctc) qdd_d, (jtc) qd_ff (nv) per tick; Python samples them. On request the measured
// chart coordinates of the task rows are stored per tick. The model is rebuilt here from
// its joints, placements and inertias, copied bit for bit by planner._kernel (revolute and
// prismatic joints only), which hands every parameter over by name (see the glue below).
// A run may simulate a perturbed plant (planner.sim.plant, the robust plans): the forward
// dynamics then use the plant's own joint placements, inertias, armature and gravity (the
// law keeps the controller's model), less the joint friction b v + c tanh(v / v_c) at
// every stage; the controller sees q (+) n_q[k] and v + n_v[k] (noise drawn in Python),
// its task error is taken on the true state, and the torque applied and stored at tick k
// is the command of tick max(k - delay, 0).
// Header-only Pinocchio: nothing links to libpinocchio_default.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/QR>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/multibody.hpp>

#include "chain.hpp"

namespace {

using Eigen::Index;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

// Moore-Penrose inverse with numpy.linalg.pinv's cut-off (max(m, n) eps sigma_max).
Mat pinv(const Mat &A) {
  Eigen::JacobiSVD<Mat> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Vec &s = svd.singularValues();
  const double cut = double(std::max(A.rows(), A.cols())) *
                     std::numeric_limits<double>::epsilon() * (s.size() ? s(0) : 0.0);
  Vec inv = Vec::Zero(s.size());
  for (Index i = 0; i < s.size(); ++i)
    if (s(i) > cut) inv(i) = 1.0 / s(i);
  return svd.matrixV() * inv.asDiagonal() * svd.matrixU().transpose();
}

// J^+ x for a wide J, m <= n (planner.controller.right_inverse): with J^T = Q R (Householder,
// Q n x m, R m x m upper), J^+ x = Q R^-T x when the diagonal of R has a ratio min / max
// above kRightInverseDiagRatio, else the SVD pseudo-inverse. Factor once (compute), apply
// to several vectors. A workspace member: its buffers are sized once per run, so a tick
// allocates nothing (the operations, and so the numbers, are those of a fresh object).
constexpr double kRightInverseDiagRatio = 1e-6;

struct RightInverse {
  Eigen::HouseholderQR<Mat> qr;
  Mat Jp;
  Vec z;  // apply's result (n)
  Index m = 0;
  bool svd = false;
  RightInverse(Index m, Index n) : qr(n, m), z(n), m(m) {}
  void compute(const Mat &J) {
    qr.compute(J.transpose());
    m = J.rows();
    const auto d = qr.matrixQR().diagonal().cwiseAbs();
    svd = !(d.minCoeff() > kRightInverseDiagRatio * d.maxCoeff());
    if (svd) Jp = pinv(J);
  }
  // J^+ x, valid until the next call.
  const Vec &apply(const Vec &x) {
    if (svd) {
      z.noalias() = Jp * x;
      return z;
    }
    z.setZero();
    z.head(m) = x;
    qr.matrixQR().topLeftCorner(m, m).triangularView<Eigen::Upper>().transpose().solveInPlace(
        z.head(m));
    qr.householderQ().applyThisOnTheLeft(z);
    return z;
  }
};

struct Workspace {  // per-run buffers, so that a tick allocates nothing
  Mat J6, J;
  Vec e, Jv, F;
  Vec3 p;  // the frame position and rotation (base frame) of the last torque evaluation
  Mat3 R;
  Vec a1, a2, a3, a4, v1, v2, v3, qs, dq;  // integrator stages (nv; qs: nq)
  Mat Minv, JM, L;  // the osc law (M^-1, J M^-1, the task-space inverse inertia)
  Vec c, G;
  Vec a_task, jdv_rows, rhs;  // the osc law's task acceleration, J_dot v rows, LU right side
  Eigen::PartialPivLU<Mat> lu;  // of the osc law's task-space inverse inertia
  Vec ddq;
  Vec tf, qm, vm, cmd;  // a plant's torque less friction, measured q and v, the command
  RightInverse Jp;  // of the task Jacobian (redundant arms)
  Vec qdd, aj, nle;  // the redundant osc law's joint acceleration, its task side; c(q, v)
  chain::Data cd;  // the rigid-body terms of the last configuration (chain.hpp)
  Mat Lc;  // the Cholesky factor of cd.M
  // The law left, for the state the plant starts the tick from, the kinematics in cd
  // (have_kin), c(q, v) in nle (have_c) and M(q) in cd.M (have_M): the plant's first
  // forward dynamics takes them instead of computing them again (the same numbers).
  bool have_kin = false, have_c = false, have_M = false;
  Workspace(Index dim, Index nq, Index nv, const chain::Tree &tree)
      : J6(Mat::Zero(6, nv)), J(dim, nv), e(dim), Jv(dim), F(dim), a1(nv), a2(nv), a3(nv),
        a4(nv), v1(nv), v2(nv), v3(nv), qs(nq), dq(nv), Minv(nv, nv), JM(dim, nv), L(dim, dim),
        c(nv), G(nv), a_task(dim), jdv_rows(dim), rhs(dim), lu(dim), ddq(nv), tf(nv), qm(nq),
        vm(nv), cmd(nv), Jp(dim, nv), qdd(nv), aj(dim), nle(nv), cd(tree), Lc(nv, nv) {}
};

enum Law { JTPD = 0, OSC = 1, JPD = 2, CTC = 3, JTC = 4 };  // the order of laws() below
enum Integrator { RK4 = 0, EULER = 1, HEUN = 2 };  // the order of planner.simulator.INTEGRATORS
enum Dynamics { ABA = 0, CRBA = 1 };  // the order of planner._kernel.DYNAMICS

struct Kernel {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::FrameIndex frame = 0;
  chain::Tree tree;  // the model as chain.hpp reads it
  Index frame_parent = 0;  // the frame's joint and placement there
  Mat3 frame_R;
  Vec3 frame_p;
  std::vector<long long> kinds;  // the joint kinds and axes the model was built from
  std::vector<Vec3> axes;
  bool world = true, gravity = true, stop = false;
  Mat3 base_R;  // base frame placement in the world
  Vec3 base_t;
  Mat3 chart_R0;  // orientation chart: z_rot(R) = rho0 + log3(R R0^T)
  Vec3 chart_rho0;
  std::vector<Index> rows;  // task rows of [position; rotation], increasing
  Vec kp, kd, v_blowup, lower, upper, velocity, effort;
  std::vector<Index> q_index;  // configuration index of each position-limited DOF
  Vec ki, i_clamp, ff_velocity;  // jtc: integral gain, integral bound, feed-forward scale
  double null_damping = 0.0, h = 0.0, dt = 0.0;  // dt: the controller period (jtc's integral)
  int substeps = 1;
  Integrator integrator;  // always set by make() from the parameters (no default here)
  Dynamics dynamics = ABA;
  int law = 0;  // the index in laws(): 0 jtpd, 1 osc, 2 jpd, 3 ctc, 4 jtc
  pinocchio::Model plant_model;  // the perturbed plant of the current run, when it has one
  pinocchio::Data plant_data;
  chain::Tree plant_tree;
};

// The robot one run simulates (planner.sim.plant.Plant): the model its dynamics integrate
// (the controller's own, or Kernel::plant_model), joint friction, a command delay in ticks
// and measurement noise. Default: the controller's model, none of the rest.
struct Plant {
  const pinocchio::Model *model;
  pinocchio::Data *data;
  const chain::Tree *tree;
  const double *viscous = nullptr, *coulomb = nullptr;  // nv each, or no friction
  double coulomb_velocity = 1.0;  // [rad/s or m/s] the width of the smooth sign
  long delay = 0;
  const double *noise_q = nullptr, *noise_v = nullptr;  // n x nv each (scaled), or none
};

// log3(E) as planner.controller.rotation_error_batch computes it.
Vec3 rotation_error(const Mat3 &E) {
  Vec3 w(E(2, 1) - E(1, 2), E(0, 2) - E(2, 0), E(1, 0) - E(0, 1));
  const double nw = std::sqrt(w(0) * w(0) + w(1) * w(1) + w(2) * w(2));
  const double theta = std::atan2(0.5 * nw, (E(0, 0) + E(1, 1) + E(2, 2) - 1.0) * 0.5);
  if (!(theta < M_PI - 1e-3)) return pinocchio::log3(E);
  return w * (theta / std::max(nw, 1e-300));
}

// The frame pose in the base frame (left in w.p, w.R) and the task error z_d - z on the
// controlled rows (left in w.e), from the world pose (p, R) of the frame: every law's.
void task_error(const Kernel &K, Vec3 p, Mat3 R, const Vec3 &p_d, const Mat3 &R_d,
                Workspace &w) {
  if (!K.world) {
    const Mat3 Rt = K.base_R.transpose();
    p = Rt * (p - K.base_t);
    R = Rt * R;
  }
  w.p = p;
  w.R = R;
  Eigen::Matrix<double, 6, 1> e6;
  e6.head<3>() = p_d - p;
  e6.tail<3>().setZero();
  if (K.rows.back() >= 3) e6.tail<3>() = rotation_error(R_d * R.transpose());
  for (Index i = 0; i < Index(K.rows.size()); ++i) w.e(i) = e6(K.rows[i]);
}

// The frame Jacobian rows of the task, rotated into the base frame (left in w.J6, w.J).
void task_jacobian(const Kernel &K, Workspace &w) {
  if (!K.world) {
    const Mat3 Rt = K.base_R.transpose();
    w.J6.topRows<3>() = (Rt * w.J6.topRows<3>()).eval();
    w.J6.bottomRows<3>() = (Rt * w.J6.bottomRows<3>()).eval();
  }
  for (Index i = 0; i < Index(K.rows.size()); ++i) w.J.row(i) = w.J6.row(K.rows[i]);
}

// The kinematics of q into w.cd and the frame's world pose (returned in p, R).
void frame_kinematics(const Kernel &K, const Vec &q, Workspace &w, Vec3 &p, Mat3 &R) {
  chain::kinematics(K.tree, w.cd, q);
  chain::frame_pose(w.cd, K.frame_parent, K.frame_R, K.frame_p, R, p);
}

// The law's share of the plant's first forward dynamics (reuse: the law saw the true
// state of a plant with the controller's model): kinematics, and c(q, v) when `c`.
void leave_for_plant(Workspace &w, bool reuse, bool c) {
  w.have_kin = reuse;
  w.have_c = reuse && c;
}

// The osc law (OscController.batch_torque for one row); zd_d, zdd_d: the task rows' rates.
// Every buffer is in the workspace, so a tick allocates nothing.
void torque_osc(Kernel &K, const Vec &q, const Vec &v, const Vec3 &p_d, const Mat3 &R_d,
                const double *zd_d, const double *zdd_d, Workspace &w, Vec &tau, bool reuse) {
  const Index dim = Index(K.rows.size()), nv = v.size();
  Vec3 p;
  Mat3 R;
  frame_kinematics(K, q, w, p, R);
  chain::frame_jacobian(K.tree, w.cd, K.frame_parent, p, w.J6);
  chain::inverse_dynamics(K.tree, w.cd, v, nullptr, w.nle, &w.G);  // c with gravity, G
  Eigen::Matrix<double, 6, 1> jdv = chain::frame_classical_bias(w.cd, K.frame_parent, K.frame_p);
  task_error(K, p, R, p_d, R_d, w);
  task_jacobian(K, w);
  if (!K.world) {
    const Mat3 Rt = K.base_R.transpose();
    jdv.head<3>() = (Rt * jdv.head<3>()).eval();
    jdv.tail<3>() = (Rt * jdv.tail<3>()).eval();
  }
  Vec &a = w.a_task, &jdv_rows = w.jdv_rows;
  for (Index i = 0; i < dim; ++i) jdv_rows(i) = jdv(K.rows[i]);
  w.c = w.nle;
  const Vec &G = w.G;
  if (K.gravity) w.c -= G;
  w.Jv.noalias() = w.J * v;
  a = Eigen::Map<const Vec>(zdd_d, dim) +
      K.kd.cwiseProduct(Eigen::Map<const Vec>(zd_d, dim) - w.Jv) + K.kp.cwiseProduct(w.e);
  chain::mass_matrix(K.tree, w.cd);
  chain::cholesky(w.cd.M, w.Lc);
  if (dim < nv) {  // redundant: resolved acceleration with the Moore-Penrose inverse
    w.Jp.compute(w.J);
    w.aj = a - jdv_rows;
    w.qdd = w.Jp.apply(w.aj);
    if (K.null_damping > 0.0) w.qdd -= K.null_damping * (v - w.Jp.apply(w.Jv));
    tau.noalias() = w.cd.M * w.qdd;
    tau += w.c;
  } else {
    chain::cholesky_inverse(w.Lc, w.Minv);
    w.JM.noalias() = w.J * w.Minv;
    w.L.noalias() = w.JM * w.J.transpose();
    w.lu.compute(w.L);
    w.rhs.noalias() = w.JM * w.c;  // evaluated first, as the product in a sum is
    w.rhs = a - jdv_rows + w.rhs;
    w.F = w.lu.solve(w.rhs);
    tau.noalias() = w.J.transpose() * w.F;
  }
  if (K.gravity) tau += G;
  leave_for_plant(w, reuse, true);
  w.have_M = reuse;
}

// Eq. 2 at one tick (JtPDController.batch_torque for one row). J6 must hold zeros in the
// columns of the joints that do not move the frame (they are never written). The task
// error is left in w.e.
void torque(Kernel &K, const Vec &q, const Vec &v, const Vec3 &p_d, const Mat3 &R_d,
            Workspace &w, Vec &tau, bool reuse) {
  Vec3 p;
  Mat3 R;
  frame_kinematics(K, q, w, p, R);
  chain::frame_jacobian(K.tree, w.cd, K.frame_parent, p, w.J6);
  task_error(K, p, R, p_d, R_d, w);
  task_jacobian(K, w);
  w.Jv.noalias() = w.J * v;
  w.F = K.kp.cwiseProduct(w.e) - K.kd.cwiseProduct(w.Jv);
  tau.noalias() = w.J.transpose() * w.F;
  if (reuse)  // the plant's c(q, v) from the same pass as G(q)
    chain::inverse_dynamics(K.tree, w.cd, v, nullptr, w.nle, K.gravity ? &w.G : nullptr);
  else if (K.gravity)
    chain::gravity(K.tree, w.cd, w.G);
  if (K.gravity) tau += w.G;
  if (K.null_damping > 0.0) {
    w.Jp.compute(w.J);
    tau -= K.null_damping * (v - w.Jp.apply(w.Jv));
  }
  leave_for_plant(w, reuse, true);
}

// The joint-space laws (planner.control.joint: JointPDController / ComputedTorqueController,
// planner.control.jtc: JointTrajectoryController .batch_torque for one row); q_d (nq), qd_d,
// qdd_d (nv; qdd_d read by ctc only; for jtc the feed-forward velocity qd_ff). The task
// error of the frame is left in w.e, its pose in w.p, w.R; jtc's integral term I (nv) is
// read and advanced to the next tick's.
void torque_joint(Kernel &K, const Vec &q, const Vec &v, const Vec3 &p_d, const Mat3 &R_d,
                  const double *q_d, const double *qd_d, const double *qdd_d, Workspace &w,
                  Vec &tau, Vec &I, bool reuse) {
  const Index nq = q.size(), nv = v.size();
  Vec3 p;
  Mat3 R;
  frame_kinematics(K, q, w, p, R);
  task_error(K, p, R, p_d, R_d, w);
  const Eigen::Map<const Vec> qd(q_d, nq), vd(qd_d, nv);
  if (nq == nv)
    w.dq = qd - q;
  else
    pinocchio::difference(K.model, q, qd, w.dq);
  if (K.law == JPD) {
    tau = K.kp.cwiseProduct(w.dq) + K.kd.cwiseProduct(vd - v);
    if (reuse)
      chain::inverse_dynamics(K.tree, w.cd, v, nullptr, w.nle, K.gravity ? &w.G : nullptr);
    else if (K.gravity)
      chain::gravity(K.tree, w.cd, w.G);
    if (K.gravity) tau += w.G;
    leave_for_plant(w, reuse, true);
    return;
  }
  leave_for_plant(w, reuse, false);
  if (K.law == JTC) {  // control_toolbox Pid::compute_command: the command, then I
    const Eigen::Map<const Vec> vff(qdd_d, nv);
    tau = K.ff_velocity.cwiseProduct(vff) +
          ((K.kp.cwiseProduct(w.dq) + I) + K.kd.cwiseProduct(vd - v));
    I = (I + (K.dt * K.ki).cwiseProduct(w.dq)).cwiseMax(-K.i_clamp).cwiseMin(K.i_clamp);
    return;
  }
  w.ddq = Eigen::Map<const Vec>(qdd_d, nv) + K.kd.cwiseProduct(vd - v) + K.kp.cwiseProduct(w.dq);
  chain::inverse_dynamics(K.tree, w.cd, v, w.ddq.data(), tau);
}

// planner.simulator.EarlyStop.violated for one sample.
bool violated(const Kernel &K, const Vec &q, const Vec &v, const Vec &tau) {
  for (Index i = 0; i < v.size(); ++i) {
    if (std::abs(v(i)) / K.velocity(i) - 1.0 > 0.0) return true;
    if (std::abs(tau(i)) / K.effort(i) - 1.0 > 0.0) return true;
  }
  for (size_t i = 0; i < K.q_index.size(); ++i) {
    const double qq = q(K.q_index[i]), span = K.upper(i) - K.lower(i);
    if ((qq - K.upper(i)) / span > 0.0 || (K.lower(i) - qq) / span > 0.0) return true;
  }
  return false;
}

struct Outcome {
  long end;
  bool diverged, stopped;
};

// out <- q (+) dq (out must not alias q).
void advance(const Kernel &K, const Vec &q, const Vec &dq, Vec &out) {
  if (K.model.nq == K.model.nv)
    out = q + dq;
  else
    pinocchio::integrate(K.model, q, dq, out);
}

// The joint accelerations of the plant M(q)^-1 (tau - tau_f - c(q, v) - g(q)): Pinocchio's
// ABA, or the joint inertia matrix (CRBA, upper triangle) and the nonlinear effects (RNEA)
// with a Cholesky solve, which costs less on short chains (planner._kernel.forward_dynamics);
// tau_f = b v + c tanh(v / v_c) when the plant has friction (PlantBatch.accel's operations).
const Vec &accel(const Kernel &K, const Plant &P, const Vec &q, const Vec &v, const Vec &tau,
                 Workspace &w) {
  const Vec *t = &tau;
  if (P.viscous) {
    for (Index i = 0; i < v.size(); ++i)
      w.tf(i) = tau(i) - (P.viscous[i] * v(i) +
                          P.coulomb[i] * std::tanh(v(i) / P.coulomb_velocity));
    t = &w.tf;
  }
  const bool fresh = !w.have_kin;  // the law's share is for the first call only
  w.have_kin = false;
  if (K.dynamics == ABA) {
    w.have_c = w.have_M = false;
    return pinocchio::aba(*P.model, *P.data, q, v, *t);
  }
  if (fresh) chain::kinematics(*P.tree, w.cd, q);
  if (!w.have_c) chain::inverse_dynamics(*P.tree, w.cd, v, nullptr, w.nle);
  if (!w.have_M) {
    chain::mass_matrix(*P.tree, w.cd);
    chain::cholesky(w.cd.M, w.Lc);
  }
  w.have_c = w.have_M = false;
  w.ddq = *t - w.nle;
  chain::cholesky_solve(w.Lc, w.ddq);
  return w.ddq;
}

// One integration step of K.h from (q, v) with tau held, in place.
void step(const Kernel &K, const Plant &P, Vec &q, Vec &v, const Vec &tau, Workspace &w) {
  const double h = K.h;
  if (K.integrator == EULER) {
    v += h * accel(K, P, q, v, tau, w);
    w.dq = h * v;
    advance(K, q, w.dq, w.qs);
    q = w.qs;
    return;
  }
  if (K.integrator == HEUN) {  // planner.backends.heun_step
    const double h2 = 0.5 * h;
    w.a1 = accel(K, P, q, v, tau, w);
    w.v1 = v + h * w.a1;
    w.dq = h * v;
    advance(K, q, w.dq, w.qs);
    w.a2 = accel(K, P, w.qs, w.v1, tau, w);
    w.dq = h2 * (v + w.v1);
    advance(K, q, w.dq, w.qs);
    q = w.qs;
    v += h2 * (w.a1 + w.a2);
    return;
  }
  const double h2 = 0.5 * h, h6 = h / 6.0;
  w.a1 = accel(K, P, q, v, tau, w);
  w.v1 = v + h2 * w.a1;
  w.dq = h2 * v;
  advance(K, q, w.dq, w.qs);
  w.a2 = accel(K, P, w.qs, w.v1, tau, w);
  w.v2 = v + h2 * w.a2;
  w.dq = h2 * w.v1;
  advance(K, q, w.dq, w.qs);
  w.a3 = accel(K, P, w.qs, w.v2, tau, w);
  w.v3 = v + h * w.a3;
  w.dq = h * w.v2;
  advance(K, q, w.dq, w.qs);
  w.a4 = accel(K, P, w.qs, w.v3, tau, w);
  w.dq = h6 * (v + 2.0 * w.v1 + 2.0 * w.v2 + w.v3);
  advance(K, q, w.dq, w.qs);
  q = w.qs;
  v += h6 * (w.a1 + 2.0 * w.a2 + 2.0 * w.a3 + w.a4);
}

// Norms of the task error w.e over its position rows and its orientation rows, as
// numpy.linalg.norm computes them (the square root of the sum of squares).
void error_norms(const Kernel &K, const Workspace &w, double &pos, double &rot) {
  double sp = 0.0, sr = 0.0;
  for (Index i = 0; i < Index(K.rows.size()); ++i) {
    if (K.rows[i] < 3) sp += w.e(i) * w.e(i);
    else sr += w.e(i) * w.e(i);
  }
  pos = std::sqrt(sp);
  rot = std::sqrt(sr);
}

// The chart coordinates of the task rows of the pose (w.p, w.R), into z (m values).
void chart_coordinates(const Kernel &K, const Workspace &w, double *z) {
  Vec3 rot = Vec3::Zero();
  if (K.rows.back() >= 3) rot = K.chart_rho0 + pinocchio::log3(w.R * K.chart_R0.transpose());
  for (size_t i = 0; i < K.rows.size(); ++i)
    z[i] = K.rows[i] < 3 ? w.p(K.rows[i]) : rot(K.rows[i] - 3);
}

// The task error (w.e) and frame pose (w.p, w.R) of the true state q, when the law saw a
// measured one.
void true_error(Kernel &K, const Vec &q, const Vec3 &p_d, const Mat3 &R_d, Workspace &w) {
  Vec3 p;
  Mat3 R;
  frame_kinematics(K, q, w, p, R);
  task_error(K, p, R, p_d, R_d, w);
}

// One run of n ticks from rest at q0 after the reference's chart coordinates Z_d (n_ref x
// 6, the last row held from tick n_ref - 1 on); writes rows 0..end of Q (n x nq), V, T
// (n x nv), of EP, ER (n): the task error norms over the position and orientation rows,
// and, when Z is given, of Z (n x m): the measured chart coordinates of the task rows; on
// the plant P (T holds the applied torques).
Outcome rollout(Kernel &K, const Plant &P, const double *Z_d, long n_ref, const double *ZD,
                const double *ZDD, const double *QD, const double *VD, const double *AD,
                const double *q0, long n, long motion_end, double *Q, double *V, double *T,
                double *EP, double *ER, double *Z) {
  const Index nq = K.model.nq, nv = K.model.nv, m = Index(K.rows.size());
  Vec q = Eigen::Map<const Vec>(q0, nq), v = Vec::Zero(nv), tau(nv);
  Vec integral = Vec::Zero(nv);  // jtc's state: the integral term I of this run
  Workspace w(m, nq, nv, *P.tree);
  Vec3 p_d;
  Mat3 R_d = Mat3::Identity();
  long row = -1;  // the reference row p_d and R_d hold
  long k_div = -1, k_viol = -1;
  Outcome out{n - 1, false, false};
  const bool noisy = P.noise_q != nullptr;
  // the plant's first forward dynamics of a tick may take what the law computed: the
  // same model, the true state, the crba route
  const bool reuse = !noisy && P.tree == &K.tree && K.dynamics == CRBA;
  Mat held;  // the commands of the last delay + 1 ticks, column k % (delay + 1)
  if (P.delay > 0) held.resize(nv, P.delay + 1);
  for (long k = 0; k < n; ++k) {
    if (std::min(k, n_ref - 1) != row) {
      row = std::min(k, n_ref - 1);
      const double *z = Z_d + 6 * row;
      p_d = Eigen::Map<const Vec3>(z);
      if (K.rows.back() >= 3)
        R_d = pinocchio::exp3(Vec3(Eigen::Map<const Vec3>(z + 3) - K.chart_rho0)) * K.chart_R0;
    }
    const Vec *qc = &q, *vc = &v;  // the state the controller sees
    if (noisy) {
      w.dq = Eigen::Map<const Vec>(P.noise_q + nv * k, nv);
      advance(K, q, w.dq, w.qm);
      w.vm = v + Eigen::Map<const Vec>(P.noise_v + nv * k, nv);
      qc = &w.qm;
      vc = &w.vm;
    }
    Vec &cmd = P.delay > 0 ? w.cmd : tau;
    if (K.law == OSC)
      torque_osc(K, *qc, *vc, p_d, R_d, ZD + m * k, ZDD + m * k, w, cmd, reuse);
    else if (K.law == JPD || K.law == CTC || K.law == JTC)
      torque_joint(K, *qc, *vc, p_d, R_d, QD + nq * k, VD + nv * k, AD ? AD + nv * k : nullptr,
                   w, cmd, integral, reuse);
    else
      torque(K, *qc, *vc, p_d, R_d, w, cmd, reuse);
    if (noisy) true_error(K, q, p_d, R_d, w);
    if (P.delay > 0) {
      held.col(k % (P.delay + 1)) = cmd;
      tau = held.col(std::max(k - P.delay, 0L) % (P.delay + 1));
    }
    Eigen::Map<Vec>(Q + k * nq, nq) = q;
    Eigen::Map<Vec>(V + k * nv, nv) = v;
    Eigen::Map<Vec>(T + k * nv, nv) = tau;
    error_norms(K, w, EP[k], ER[k]);
    if (Z) chart_coordinates(K, w, Z + m * k);
    // _Watch.check, decided at every tick: the same first ticks, so the same end.
    bool bad = false;
    for (Index i = 0; i < nv; ++i)
      bad = bad || !std::isfinite(tau(i)) || !(std::abs(v(i)) < K.v_blowup(i));
    if (bad && k_div < 0) k_div = k;
    if (K.stop && k_viol < 0 && violated(K, q, v, tau)) k_viol = k;
    long end = n - 1;
    bool stopped = false;
    if (k_viol >= 0) {
      const long s = std::max(k_viol, motion_end);
      stopped = s < end;
      if (stopped) end = s;
    }
    const bool diverged = k_div >= 0 && k_div <= end;
    if (diverged) end = k_div;
    if (end <= k) {
      out = Outcome{end, diverged, stopped && !diverged};
      break;
    }
    for (int s = 0; s < K.substeps; ++s) step(K, P, q, v, tau, w);
  }
  return out;
}

// ---- Python glue -------------------------------------------------------------------
// make(params) and run(kernel, buffers) take dicts. Every entry is read here by its name
// (planner._kernel.parameters lists and documents them) and checked for its type and
// size, so no entry depends on the position of another.

std::string bad(const char *name, const std::string &what) {
  return std::string("kernel parameter '") + name + "': " + what;
}

PyObject *entry(PyObject *dict, const char *name) {  // borrowed reference
  PyObject *x = PyDict_GetItemString(dict, name);
  if (!x) throw std::invalid_argument(bad(name, "missing"));
  return x;
}

// A named C-contiguous buffer of float64 (kind 'd') or int64 (kind 'q') with `size`
// items (-1: any size).
class Buffer {
 public:
  Buffer(PyObject *dict, const char *name, char kind, Py_ssize_t size, bool writable = false) {
    const int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(entry(dict, name), &view_, flags) != 0) {
      PyErr_Clear();
      throw std::invalid_argument(bad(name, writable ? "not a writable C-contiguous array"
                                                     : "not a C-contiguous array"));
    }
    const char f = view_.format ? view_.format[std::strlen(view_.format) - 1] : 'B';
    std::string error;
    if (view_.itemsize != 8 || (kind == 'd' ? f != 'd' : (f != 'q' && f != 'l')))
      error = kind == 'd' ? "not float64" : "not int64";
    else if (size >= 0 && this->size() != size)
      error = "has " + std::to_string(this->size()) + " values, expected " + std::to_string(size);
    if (!error.empty()) {
      PyBuffer_Release(&view_);
      throw std::invalid_argument(bad(name, error));
    }
  }
  Buffer(const Buffer &) = delete;
  Buffer &operator=(const Buffer &) = delete;
  ~Buffer() { PyBuffer_Release(&view_); }
  Py_ssize_t size() const { return view_.len / 8; }
  const double *f64() const { return static_cast<const double *>(view_.buf); }
  double *out() const { return static_cast<double *>(view_.buf); }
  const long long *i64() const { return static_cast<const long long *>(view_.buf); }
  Vec vec() const { return Eigen::Map<const Vec>(f64(), size()); }
  std::vector<Index> index() const { return std::vector<Index>(i64(), i64() + size()); }

 private:
  Py_buffer view_{};
};

double number(PyObject *dict, const char *name) {
  const double x = PyFloat_AsDouble(entry(dict, name));
  if (x == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    throw std::invalid_argument(bad(name, "not a number"));
  }
  return x;
}

long long integer(PyObject *dict, const char *name) {
  PyObject *x = entry(dict, name);
  const long long i = PyLong_Check(x) ? PyLong_AsLongLong(x) : -1;
  if (!PyLong_Check(x) || (i == -1 && PyErr_Occurred())) {
    PyErr_Clear();
    throw std::invalid_argument(bad(name, "not an integer"));
  }
  return i;
}

bool flag(PyObject *dict, const char *name) {
  PyObject *x = entry(dict, name);
  if (!PyBool_Check(x)) throw std::invalid_argument(bad(name, "not a bool"));
  return x == Py_True;
}

void destroy(PyObject *capsule) {
  delete static_cast<Kernel *>(PyCapsule_GetPointer(capsule, "planner.rollout.Kernel"));
}

pinocchio::SE3 to_se3(const double *x) {  // rotation row by row, then translation
  return pinocchio::SE3(Mat3(Eigen::Map<const RowMat3>(x)), Vec3(Eigen::Map<const Vec3>(x + 9)));
}

// Joint kinds in the order of planner._kernel.JOINT_KINDS.
pinocchio::JointModel joint_model(long long kind, const Vec3 &axis) {
  using namespace pinocchio;
  switch (kind) {
  case 0: return JointModelRX();
  case 1: return JointModelRY();
  case 2: return JointModelRZ();
  case 3: return JointModelRUBX();
  case 4: return JointModelRUBY();
  case 5: return JointModelRUBZ();
  case 6: return JointModelPX();
  case 7: return JointModelPY();
  case 8: return JointModelPZ();
  case 9: return JointModelRevoluteUnaligned(axis);
  case 10: return JointModelRevoluteUnboundedUnaligned(axis);
  case 11: return JointModelPrismaticUnaligned(axis);
  default: throw std::invalid_argument(bad("joint_kinds", "unsupported joint kind"));
  }
}

// The model: per joint its kind, axis, parent, placement and inertia; armature, gravity,
// and the controlled frame.
void build_model(Kernel &K, PyObject *p) {
  const Buffer kinds(p, "joint_kinds", 'q', -1);
  const Py_ssize_t nj = kinds.size();
  const Buffer axes(p, "joint_axes", 'd', 3 * nj), parents(p, "joint_parents", 'q', nj);
  const Buffer placements(p, "joint_placements", 'd', 12 * nj);
  const Buffer inertias(p, "inertias", 'd', 13 * nj);
  pinocchio::Model &model = K.model;
  for (Py_ssize_t j = 0; j < nj; ++j) {
    const long long parent = parents.i64()[j];
    if (parent < 0 || parent > j) throw std::invalid_argument(bad("joint_parents", "not a tree"));
    const auto id = model.addJoint(
        pinocchio::JointIndex(parent),
        joint_model(kinds.i64()[j], Eigen::Map<const Vec3>(axes.f64() + 3 * j)),
        to_se3(placements.f64() + 12 * j), "joint" + std::to_string(j + 1));
    const double *y = inertias.f64() + 13 * j;
    model.inertias[id] = pinocchio::Inertia(y[0], Eigen::Map<const Vec3>(y + 1),
                                            Mat3(Eigen::Map<const RowMat3>(y + 4)));
  }
  model.armature = Buffer(p, "armature", 'd', model.nv).vec();
  model.gravity =
      pinocchio::Motion(Eigen::Matrix<double, 6, 1>(Buffer(p, "gravity", 'd', 6).vec()));
  const long long parent = integer(p, "frame_parent");
  if (parent < 0 || parent > nj) throw std::invalid_argument(bad("frame_parent", "no such joint"));
  const pinocchio::SE3 frame = to_se3(Buffer(p, "frame_placement", 'd', 12).f64());
  K.frame = model.addFrame(pinocchio::Frame("controlled", pinocchio::JointIndex(parent), frame,
                                            pinocchio::OP_FRAME),
                           false);
  K.data = pinocchio::Data(model);
  K.kinds.assign(kinds.i64(), kinds.i64() + nj);
  K.axes.clear();
  for (Py_ssize_t j = 0; j < nj; ++j) K.axes.emplace_back(Eigen::Map<const Vec3>(axes.f64() + 3 * j));
  K.tree = chain::make_tree(model, K.kinds, K.axes);
  K.frame_parent = Index(parent);
  K.frame_R = frame.rotation();
  K.frame_p = frame.translation();
}

// The controller, integrator and stop rules, after the model (their sizes follow from it).
void set_controller(Kernel &K, PyObject *p) {
  const Index nq = K.model.nq, nv = K.model.nv;
  K.world = flag(p, "world_base");
  const pinocchio::SE3 base = to_se3(Buffer(p, "base_placement", 'd', 12).f64());
  K.base_R = base.rotation();
  K.base_t = base.translation();
  K.chart_R0 = Mat3(Eigen::Map<const RowMat3>(Buffer(p, "chart_R0", 'd', 9).f64()));
  K.chart_rho0 = Buffer(p, "chart_rho0", 'd', 3).vec();
  K.rows = Buffer(p, "task_rows", 'q', -1).index();
  const Index m = Index(K.rows.size());
  for (Index i = 0; i < m; ++i)
    if (K.rows[i] < 0 || K.rows[i] > 5 || (i > 0 && K.rows[i] <= K.rows[i - 1]))
      throw std::invalid_argument(bad("task_rows", "not increasing rows of 0..5"));
  if (m == 0) throw std::invalid_argument(bad("task_rows", "empty"));
  const long long law = integer(p, "law");
  if (law < JTPD || law > JTC)
    throw std::invalid_argument(
        bad("law", "not 0 (jtpd), 1 (osc), 2 (jpd), 3 (ctc) or 4 (jtc)"));
  K.law = int(law);
  const Index gains = K.law >= JPD ? nv : m;  // per joint for the joint-space laws
  K.kp = Buffer(p, "kp", 'd', gains).vec();
  K.kd = Buffer(p, "kd", 'd', gains).vec();
  K.null_damping = number(p, "null_damping");
  if (K.law == JTC) {
    K.ki = Buffer(p, "ki", 'd', nv).vec();
    K.i_clamp = Buffer(p, "i_clamp", 'd', nv).vec();
    K.ff_velocity = Buffer(p, "ff_velocity", 'd', nv).vec();
    K.dt = number(p, "dt");
    if (!(K.dt > 0.0)) throw std::invalid_argument(bad("dt", "must be > 0"));
  }
  K.gravity = flag(p, "gravity_compensation");
  K.h = number(p, "h");
  const long long substeps = integer(p, "substeps");
  if (substeps < 1) throw std::invalid_argument(bad("substeps", "must be >= 1"));
  K.substeps = int(substeps);
  const long long integrator = integer(p, "integrator");
  if (integrator != RK4 && integrator != EULER && integrator != HEUN)
    throw std::invalid_argument(bad("integrator", "unknown integrator"));
  K.integrator = Integrator(integrator);
  const long long dynamics = integer(p, "dynamics");
  if (dynamics != ABA && dynamics != CRBA)
    throw std::invalid_argument(bad("dynamics", "not 0 (aba) or 1 (crba)"));
  K.dynamics = Dynamics(dynamics);
  K.v_blowup = Buffer(p, "v_blowup", 'd', nv).vec();
  K.stop = flag(p, "early_stop");
  K.q_index = Buffer(p, "stop_q_index", 'q', -1).index();
  const Py_ssize_t k = Py_ssize_t(K.q_index.size());
  for (const Index i : K.q_index)
    if (i < 0 || i >= nq) throw std::invalid_argument(bad("stop_q_index", "out of range"));
  K.lower = Buffer(p, "stop_lower", 'd', k).vec();
  K.upper = Buffer(p, "stop_upper", 'd', k).vec();
  K.velocity = Buffer(p, "stop_velocity", 'd', nv).vec();
  K.effort = Buffer(p, "stop_effort", 'd', nv).vec();
}

PyObject *make(PyObject *, PyObject *params) {
  if (!PyDict_Check(params)) {
    PyErr_SetString(PyExc_TypeError, "make() takes a dict of kernel parameters");
    return nullptr;
  }
  auto *K = new Kernel();
  try {
    build_model(*K, params);
    set_controller(*K, params);
  } catch (const std::exception &exc) {
    delete K;
    PyErr_SetString(PyExc_ValueError, exc.what());
    return nullptr;
  }
  PyObject *capsule = PyCapsule_New(K, "planner.rollout.Kernel", destroy);
  if (!capsule) delete K;
  return capsule;
}

// The plant's own model for this run: the kernel's model with the joint placements,
// inertias, armature and gravity of the run's buffers (planner._kernel.plant_buffers).
void set_plant_model(Kernel &K, PyObject *b, Plant &P) {
  const Py_ssize_t nj = Py_ssize_t(K.model.njoints) - 1, nv = K.model.nv;
  const Buffer placements(b, "plant_placements", 'd', 12 * nj);
  const Buffer inertias(b, "plant_inertias", 'd', 13 * nj);
  const Buffer armature(b, "plant_armature", 'd', nv), gravity(b, "plant_gravity", 'd', 6);
  K.plant_model = K.model;
  for (Py_ssize_t j = 0; j < nj; ++j) {
    K.plant_model.jointPlacements[j + 1] = to_se3(placements.f64() + 12 * j);
    const double *y = inertias.f64() + 13 * j;
    K.plant_model.inertias[j + 1] = pinocchio::Inertia(
        y[0], Eigen::Map<const Vec3>(y + 1), Mat3(Eigen::Map<const RowMat3>(y + 4)));
  }
  K.plant_model.armature = armature.vec();
  K.plant_model.gravity = pinocchio::Motion(Eigen::Matrix<double, 6, 1>(gravity.vec()));
  K.plant_data = pinocchio::Data(K.plant_model);
  K.plant_tree = chain::make_tree(K.plant_model, K.kinds, K.axes);
  P.model = &K.plant_model;
  P.data = &K.plant_data;
  P.tree = &K.plant_tree;
}

PyObject *run(PyObject *, PyObject *args) {
  PyObject *capsule, *b;
  if (!PyArg_ParseTuple(args, "OO!", &capsule, &PyDict_Type, &b)) return nullptr;
  auto *K = static_cast<Kernel *>(PyCapsule_GetPointer(capsule, "planner.rollout.Kernel"));
  if (!K) return nullptr;
  const Py_ssize_t nq = K->model.nq, nv = K->model.nv;
  Outcome o{};
  std::string error;
  try {
    const long long n = integer(b, "n_ticks");
    if (n < 1) throw std::invalid_argument(bad("n_ticks", "must be >= 1"));
    const Buffer z_d(b, "z_d", 'd', -1);
    const Py_ssize_t n_ref = z_d.size() / 6;
    if (n_ref < 1 || n_ref > n || z_d.size() != 6 * n_ref)
      throw std::invalid_argument(bad("z_d", "not (n_ref, 6) with 1 <= n_ref <= n_ticks"));
    const Buffer q0(b, "q0", 'd', nq);
    const Buffer Q(b, "q", 'd', n * nq, true), V(b, "v", 'd', n * nv, true);
    const Buffer T(b, "tau", 'd', n * nv, true);
    const Buffer EP(b, "e_pos", 'd', n, true), ER(b, "e_rot", 'd', n, true);
    const long long motion_end = integer(b, "motion_end");
    const Py_ssize_t m = Py_ssize_t(K->rows.size());
    std::unique_ptr<Buffer> z;  // the measured chart coordinates, when asked for
    if (PyDict_GetItemString(b, "z")) z.reset(new Buffer(b, "z", 'd', n * m, true));
    std::unique_ptr<Buffer> zd, zdd;  // the reference rates, read by the osc law only
    if (K->law == OSC) {
      zd.reset(new Buffer(b, "zd_d", 'd', n * m));
      zdd.reset(new Buffer(b, "zdd_d", 'd', n * m));
    }
    const double *ZD = zd ? zd->f64() : nullptr, *ZDD = zdd ? zdd->f64() : nullptr;
    std::unique_ptr<Buffer> qd, vd, ad;  // the joint reference, read by jpd, ctc, jtc only
    if (K->law == JPD || K->law == CTC || K->law == JTC) {
      qd.reset(new Buffer(b, "q_d", 'd', n * nq));
      vd.reset(new Buffer(b, "qd_d", 'd', n * nv));
      if (K->law == CTC) ad.reset(new Buffer(b, "qdd_d", 'd', n * nv));
      if (K->law == JTC) ad.reset(new Buffer(b, "qd_ff", 'd', n * nv));  // in qdd_d's slot
    }
    const double *QD = qd ? qd->f64() : nullptr, *VD = vd ? vd->f64() : nullptr;
    const double *AD = ad ? ad->f64() : nullptr;
    Plant P{&K->model, &K->data, &K->tree};
    if (PyDict_GetItemString(b, "plant_inertias")) set_plant_model(*K, b, P);
    std::unique_ptr<Buffer> vis, cou, noise_q, noise_v;  // held until the run ends
    if (PyDict_GetItemString(b, "viscous")) {
      vis.reset(new Buffer(b, "viscous", 'd', nv));
      cou.reset(new Buffer(b, "coulomb", 'd', nv));
      P.viscous = vis->f64();
      P.coulomb = cou->f64();
      P.coulomb_velocity = number(b, "coulomb_velocity");
      if (!(P.coulomb_velocity > 0.0))
        throw std::invalid_argument(bad("coulomb_velocity", "must be > 0"));
    }
    if (PyDict_GetItemString(b, "delay")) {
      const long long delay = integer(b, "delay");
      if (delay < 0) throw std::invalid_argument(bad("delay", "must be >= 0"));
      P.delay = long(delay);
    }
    if (PyDict_GetItemString(b, "noise_q")) {
      noise_q.reset(new Buffer(b, "noise_q", 'd', n * nv));
      noise_v.reset(new Buffer(b, "noise_v", 'd', n * nv));
      P.noise_q = noise_q->f64();
      P.noise_v = noise_v->f64();
    }
    Py_BEGIN_ALLOW_THREADS;
    try {
      o = rollout(*K, P, z_d.f64(), long(n_ref), ZD, ZDD, QD, VD, AD, q0.f64(), long(n), long(motion_end),
                  Q.out(), V.out(), T.out(), EP.out(), ER.out(), z ? z->out() : nullptr);
    } catch (const std::exception &exc) {
      error = exc.what();
    }
    Py_END_ALLOW_THREADS;
  } catch (const std::invalid_argument &exc) {
    PyErr_SetString(PyExc_ValueError, exc.what());
    return nullptr;
  }
  if (!error.empty()) {
    PyErr_SetString(PyExc_RuntimeError, error.c_str());
    return nullptr;
  }
  return Py_BuildValue("lOO", o.end, o.diverged ? Py_True : Py_False,
                       o.stopped ? Py_True : Py_False);
}

PyObject *laws(PyObject *, PyObject *) {
  return Py_BuildValue("(sssss)", "jtpd", "osc", "jpd", "ctc", "jtc");
}

PyMethodDef methods[] = {
    {"laws", laws, METH_NOARGS, "The torque laws this kernel runs."},
    {"make", make, METH_O, "Build a rollout kernel from a dict of named parameters."},
    {"run", run, METH_VARARGS,
     "run(kernel, buffers): one closed-loop run; returns (end tick, diverged, stopped)."},
    {nullptr, nullptr, 0, nullptr}};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_rollout",
                      "Compiled closed-loop rollouts (see planner._kernel).", -1, methods};

}  // namespace

// The version of the make/run contract; planner.sim.kernel refuses a build of another one.
PyMODINIT_FUNC PyInit__rollout() {
  PyObject *m = PyModule_Create(&module);
  if (m && PyModule_AddIntConstant(m, "CONTRACT", 8) != 0) {
    Py_DECREF(m);
    return nullptr;
  }
  return m;
}
