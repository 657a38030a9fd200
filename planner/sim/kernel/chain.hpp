// Rigid-body terms of a tree of one-DOF joints (revolute or prismatic, axis-aligned or
// not, bounded or unbounded: every joint kind the kernel builds), all read from one pass
// of forward kinematics per configuration.
//
// Why not Pinocchio's calls: at a tick's state (q, v) the kernel needs the frame pose and
// Jacobian and G(q) for the law, then M(q) and c(q, v) for the plant, and M, c again at
// the integrator's next stage. Pinocchio's separate algorithms (frame Jacobian, gravity,
// CRBA, RNEA) each redo the joint transforms and work through generic joint variants;
// here the transforms of q are computed once and every term reads them, with the one
// nonzero of an aligned joint's motion subspace used as such. A planar3 tick went from
// 2.1 to 1.35 us (docs/performance.md); the runs agree with the Python backend
// (Pinocchio's algorithms) and the oracle to rounding for every law on every joint kind
// (tests/control/test_laws.py, tests/sim/test_kernel.py).
//
// The recursions are the textbook ones (Featherstone, "Rigid Body Dynamics Algorithms",
// 2008: the recursive Newton-Euler algorithm, sec. 5.3; the composite-rigid-body
// algorithm, sec. 6.2), in each joint's own frame. Conventions are Pinocchio's: a motion
// is (linear v, angular w), a force (linear f, moment n), both at the frame's origin;
// liMi maps a child joint's coordinates into its parent's, x_p = R x_c + p.
#pragma once

#include <cmath>
#include <vector>

#include <pinocchio/multibody.hpp>

namespace chain {

using Eigen::Index;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// A spatial inertia about a frame's origin: mass m, first moment h = m c, rotational
// inertia I about the origin (the form in which composite inertias add up).
struct Body {
  double m = 0.0;
  Vec3 h = Vec3::Zero();
  Mat3 I = Mat3::Zero();
};

struct Joint {
  Index parent = 0;  // 0: the universe
  Index iq = 0, iv = 0;  // configuration and velocity index
  bool prismatic = false, unbounded = false;  // unbounded revolute: q = (cos, sin)
  int aligned = -1;  // 0, 1, 2: the axis is x, y or z; -1: any axis
  Vec3 axis = Vec3::UnitZ();
  Mat3 R0 = Mat3::Identity();  // the joint placement in the parent joint's frame
  Vec3 p0 = Vec3::Zero();
  double mass = 0.0;  // the link's inertia: mass, centre of mass, rotational inertia
  Vec3 com = Vec3::Zero();  // about the centre of mass
  Mat3 I_com = Mat3::Zero();
  Body body;  // the same inertia about the joint's origin
  double armature = 0.0;
};

// The tree in Pinocchio's joint order (a parent before its children, depth first);
// joints[0] is the universe.
struct Tree {
  std::vector<Joint> joints;
  Vec3 gravity = Vec3::Zero();  // linear [m/s^2]
  Index nv = 0;
};

// kinds: the kernel's joint kind codes (planner.sim.kernel.JOINT_KINDS), one per joint;
// axes: each joint's axis (read for the unaligned kinds).
inline Tree make_tree(const pinocchio::Model &model, const std::vector<long long> &kinds,
                      const std::vector<Vec3> &axes) {
  Tree t;
  t.joints.resize(model.njoints);
  t.gravity = model.gravity.linear();
  t.nv = model.nv;
  for (pinocchio::JointIndex i = 1; i < pinocchio::JointIndex(model.njoints); ++i) {
    Joint &j = t.joints[i];
    const long long kind = kinds[i - 1];
    j.parent = Index(model.parents[i]);
    j.iq = model.idx_qs[i];
    j.iv = model.idx_vs[i];
    j.prismatic = (kind >= 6 && kind <= 8) || kind == 11;
    j.unbounded = (kind >= 3 && kind <= 5) || kind == 10;
    if (kind <= 8) {
      j.aligned = int(kind % 3);
      j.axis = Vec3::Unit(j.aligned);
    } else {
      j.axis = axes[i - 1];  // as Pinocchio's unaligned joints take it
    }
    j.R0 = model.jointPlacements[i].rotation();
    j.p0 = model.jointPlacements[i].translation();
    const pinocchio::Inertia &Y = model.inertias[i];
    j.mass = Y.mass();
    j.com = Y.lever();
    j.I_com = Y.inertia().matrix();
    j.body.m = j.mass;
    j.body.h = j.mass * j.com;
    // I_O = I_c - m [c]x^2 = I_c + m (|c|^2 I - c c^T)
    j.body.I = j.I_com + j.mass * (j.com.squaredNorm() * Mat3::Identity() - j.com * j.com.transpose());
    j.armature = model.armature[j.iv];
  }
  return t;
}

// Per-configuration buffers, one entry per joint.
struct Data {
  std::vector<Mat3> R, oR;  // liMi and oMi
  std::vector<Vec3> p, op;
  std::vector<Vec3> vl, vw, al, aw, gl, gw;  // velocity, bias acceleration, gravity's
  std::vector<Vec3> fl, fn, hl, hn;  // forces of the bias and of gravity
  std::vector<Body> Y;  // composite inertias
  Mat M;  // the joint inertia matrix, both triangles
  explicit Data(const Tree &t)
      : R(t.joints.size()), oR(t.joints.size()), p(t.joints.size()), op(t.joints.size()),
        vl(t.joints.size()), vw(t.joints.size()), al(t.joints.size()), aw(t.joints.size()),
        gl(t.joints.size()), gw(t.joints.size()), fl(t.joints.size()), fn(t.joints.size()),
        hl(t.joints.size()), hn(t.joints.size()), Y(t.joints.size()),
        M(Mat::Zero(t.nv, t.nv)) {}
};

// The joint's own rotation for the angle of cosine c and sine s.
inline Mat3 joint_rotation(const Joint &j, double c, double s) {
  Mat3 R;
  switch (j.aligned) {
  case 0: R << 1, 0, 0, 0, c, -s, 0, s, c; return R;
  case 1: R << c, 0, s, 0, 1, 0, -s, 0, c; return R;
  case 2: R << c, -s, 0, s, c, 0, 0, 0, 1; return R;
  default: break;
  }
  const Vec3 &u = j.axis;
  Mat3 K;
  K << 0, -u(2), u(1), u(2), 0, -u(0), -u(1), u(0), 0;
  return c * Mat3::Identity() + s * K + (1.0 - c) * (u * u.transpose());
}

// liMi and oMi of configuration q.
inline void kinematics(const Tree &t, Data &d, const Vec &q) {
  d.oR[0].setIdentity();
  d.op[0].setZero();
  for (size_t i = 1; i < t.joints.size(); ++i) {
    const Joint &j = t.joints[i];
    if (j.prismatic) {
      d.R[i] = j.R0;
      d.p[i] = j.p0 + j.R0 * (j.axis * q(j.iq));
    } else {
      const double x = q(j.iq);
      const double c = j.unbounded ? x : std::cos(x), s = j.unbounded ? q(j.iq + 1) : std::sin(x);
      d.R[i].noalias() = j.R0 * joint_rotation(j, c, s);
      d.p[i] = j.p0;
    }
    if (j.parent > 0) {
      d.oR[i].noalias() = d.oR[j.parent] * d.R[i];
      d.op[i] = d.op[j.parent] + d.oR[j.parent] * d.p[i];
    } else {
      d.oR[i] = d.R[i];
      d.op[i] = d.p[i];
    }
  }
}

// The joint's motion subspace S q for a scalar q, added to the motion (l, w).
inline void add_subspace(const Joint &j, double x, Vec3 &l, Vec3 &w) {
  Vec3 &target = j.prismatic ? l : w;
  if (j.aligned >= 0)
    target(j.aligned) += x;
  else
    target += j.axis * x;
}

// S . (f, n): the component of a force along the joint's motion subspace.
inline double project(const Joint &j, const Vec3 &f, const Vec3 &n) {
  const Vec3 &part = j.prismatic ? f : n;
  return j.aligned >= 0 ? part(j.aligned) : j.axis.dot(part);
}

// The force of a link's inertia on the motion (l, w): (m (l - c x w), I_c w + c x f).
inline void inertia_times(const Joint &j, const Vec3 &l, const Vec3 &w, Vec3 &f, Vec3 &n) {
  f = j.mass * (l - j.com.cross(w));
  n = j.I_com * w + j.com.cross(f);
}

// After kinematics(q): the inverse dynamics M(q) qdd + c(q, v) into tau (qdd null: the
// nonlinear effects c(q, v), gravity included), and with g the gravity torque G(q) from
// the same pass. Leaves each joint's velocity and bias acceleration (gravity's own in
// gl, gw: the bias without gravity is (al - gl, aw - gw)) in d.
inline void inverse_dynamics(const Tree &t, Data &d, const Vec &v, const double *qdd, Vec &tau,
                             Vec *g = nullptr) {
  const size_t n = t.joints.size();
  d.vl[0].setZero();
  d.vw[0].setZero();
  d.al[0] = -t.gravity;
  d.aw[0].setZero();
  d.gl[0] = -t.gravity;
  d.gw[0].setZero();
  for (size_t i = 1; i < n; ++i) {
    const Joint &j = t.joints[i];
    const Index k = j.parent;
    const Mat3 &R = d.R[i];
    const Vec3 &p = d.p[i];
    // motions of the parent, into this joint's frame: (R^T (l - p x w), R^T w)
    d.vl[i].noalias() = R.transpose() * (d.vl[k] - p.cross(d.vw[k]));
    d.vw[i].noalias() = R.transpose() * d.vw[k];
    d.al[i].noalias() = R.transpose() * (d.al[k] - p.cross(d.aw[k]));
    d.aw[i].noalias() = R.transpose() * d.aw[k];
    const double qd = v(j.iv);
    add_subspace(j, qd, d.vl[i], d.vw[i]);
    // a += v x (S qd)
    Vec3 sl = Vec3::Zero(), sw = Vec3::Zero();
    add_subspace(j, qd, sl, sw);
    d.al[i] += d.vw[i].cross(sl) + d.vl[i].cross(sw);
    d.aw[i] += d.vw[i].cross(sw);
    if (qdd) add_subspace(j, qdd[j.iv], d.al[i], d.aw[i]);
    // f = I a + v x* (I v)
    Vec3 bl, bn;
    inertia_times(j, d.vl[i], d.vw[i], bl, bn);
    inertia_times(j, d.al[i], d.aw[i], d.fl[i], d.fn[i]);
    d.fl[i] += d.vw[i].cross(bl);
    d.fn[i] += d.vw[i].cross(bn) + d.vl[i].cross(bl);
    if (g) {
      d.gl[i].noalias() = R.transpose() * (d.gl[k] - p.cross(d.gw[k]));
      d.gw[i].noalias() = R.transpose() * d.gw[k];
      inertia_times(j, d.gl[i], d.gw[i], d.hl[i], d.hn[i]);
    }
  }
  for (size_t i = n - 1; i >= 1; --i) {
    const Joint &j = t.joints[i];
    tau(j.iv) = project(j, d.fl[i], d.fn[i]);
    if (qdd) tau(j.iv) += j.armature * qdd[j.iv];
    if (g) (*g)(j.iv) = project(j, d.hl[i], d.hn[i]);
    if (j.parent > 0) {  // the force on the parent: (R f, R n + p x R f)
      const Mat3 &R = d.R[i];
      const Vec3 Rf = R * d.fl[i];
      d.fl[j.parent] += Rf;
      d.fn[j.parent] += R * d.fn[i] + d.p[i].cross(Rf);
      if (g) {
        const Vec3 Rh = R * d.hl[i];
        d.hl[j.parent] += Rh;
        d.hn[j.parent] += R * d.hn[i] + d.p[i].cross(Rh);
      }
    }
  }
}

// After kinematics(q): G(q) alone.
inline void gravity(const Tree &t, Data &d, Vec &g) {
  const size_t n = t.joints.size();
  d.gl[0] = -t.gravity;
  d.gw[0].setZero();
  for (size_t i = 1; i < n; ++i) {
    const Joint &j = t.joints[i];
    const Mat3 &R = d.R[i];
    d.gl[i].noalias() = R.transpose() * (d.gl[j.parent] - d.p[i].cross(d.gw[j.parent]));
    d.gw[i].noalias() = R.transpose() * d.gw[j.parent];
    inertia_times(j, d.gl[i], d.gw[i], d.hl[i], d.hn[i]);
  }
  for (size_t i = n - 1; i >= 1; --i) {
    const Joint &j = t.joints[i];
    g(j.iv) = project(j, d.hl[i], d.hn[i]);
    if (j.parent > 0) {
      const Vec3 Rh = d.R[i] * d.hl[i];
      d.hl[j.parent] += Rh;
      d.hn[j.parent] += d.R[i] * d.hn[i] + d.p[i].cross(Rh);
    }
  }
}

// [a]x [b]x + [b]x [a]x = a b^T + b a^T - 2 (a . b) I
inline Mat3 skew_sym_product(const Vec3 &a, const Vec3 &b) {
  return a * b.transpose() + b * a.transpose() - 2.0 * a.dot(b) * Mat3::Identity();
}

// After kinematics(q): the joint inertia matrix M(q), armature included, both triangles,
// into d.M.
inline void mass_matrix(const Tree &t, Data &d) {
  const size_t n = t.joints.size();
  for (size_t i = 1; i < n; ++i) d.Y[i] = t.joints[i].body;
  for (size_t i = n - 1; i >= 1; --i) {
    const Joint &j = t.joints[i];
    Body &Y = d.Y[i];
    // F = Y S: (m l - h x w, I w + h x l) for S = (l, w)
    Vec3 sl = Vec3::Zero(), sw = Vec3::Zero();
    add_subspace(j, 1.0, sl, sw);
    Vec3 Fl = Y.m * sl - Y.h.cross(sw);
    Vec3 Fn = Y.I * sw + Y.h.cross(sl);
    d.M(j.iv, j.iv) = project(j, Fl, Fn) + j.armature;
    for (Index k = Index(i); t.joints[k].parent > 0; k = t.joints[k].parent) {
      const Vec3 Rf = d.R[k] * Fl;
      Fn = d.R[k] * Fn + d.p[k].cross(Rf);
      Fl = Rf;
      const Joint &a = t.joints[t.joints[k].parent];
      d.M(a.iv, j.iv) = d.M(j.iv, a.iv) = project(a, Fl, Fn);
    }
    if (j.parent > 0) {  // Y into the parent's frame: m, R h + m p, and
      // R I R^T - ([R h]x [p]x + [p]x [R h]x) - m [p]x^2
      Body &P = d.Y[j.parent];
      const Mat3 &R = d.R[i];
      const Vec3 &p = d.p[i];
      const Vec3 Rh = R * Y.h;
      P.m += Y.m;
      P.h += Rh + Y.m * p;
      P.I += R * Y.I * R.transpose() - skew_sym_product(Rh, p) +
             Y.m * (p.squaredNorm() * Mat3::Identity() - p * p.transpose());
    }
  }
}

// After kinematics(q): the world pose of a frame on joint `parent` at (R_f, p_f) there.
inline void frame_pose(const Data &d, Index parent, const Mat3 &R_f, const Vec3 &p_f, Mat3 &oR,
                       Vec3 &op) {
  oR.noalias() = d.oR[parent] * R_f;
  op = d.op[parent] + d.oR[parent] * p_f;
}

// After kinematics(q) and frame_pose: the frame's Jacobian in LOCAL_WORLD_ALIGNED (rows
// 0-2: the velocity of the frame's origin, 3-5: the angular velocity, in world axes)
// into J6 (6 x nv); the columns of joints that do not carry the frame are not written.
inline void frame_jacobian(const Tree &t, const Data &d, Index parent, const Vec3 &op,
                           Mat &J6) {
  for (Index k = parent; k > 0; k = t.joints[k].parent) {
    const Joint &j = t.joints[k];
    const Mat3 &R = d.oR[k];
    if (j.prismatic) {
      J6.block<3, 1>(0, j.iv) = j.aligned >= 0 ? Vec3(R.col(j.aligned)) : Vec3(R * j.axis);
      J6.block<3, 1>(3, j.iv).setZero();
    } else {
      const Vec3 w = j.aligned >= 0 ? Vec3(R.col(j.aligned)) : Vec3(R * j.axis);
      J6.block<3, 1>(0, j.iv) = w.cross(op - d.op[k]);
      J6.block<3, 1>(3, j.iv) = w;
    }
  }
}

// The frame's classical acceleration J_dot v in LOCAL_WORLD_ALIGNED (linear: the
// acceleration of its origin at qdd = 0, angular: that of its rotation, world axes), after
// inverse_dynamics with g (the bias without gravity is al - gl, aw - gw).
inline Eigen::Matrix<double, 6, 1> frame_classical_bias(const Data &d, Index parent,
                                                        const Vec3 &p_f) {
  // the parent joint's velocity and bias acceleration, moved to the frame (still in
  // the parent joint's axes): v at p_f is l + w x p_f
  const Vec3 &w = d.vw[parent];
  const Vec3 l = d.vl[parent] + w.cross(p_f);
  const Vec3 aw = d.aw[parent] - d.gw[parent];
  const Vec3 al = d.al[parent] - d.gl[parent] + aw.cross(p_f);
  const Mat3 &oR = d.oR[parent];
  Eigen::Matrix<double, 6, 1> out;
  out.head<3>() = oR * (al + w.cross(l));
  out.tail<3>() = oR * aw;
  return out;
}

// Cholesky factor L (lower, L L^T = A, A symmetric positive definite, n x n) into L.
inline void cholesky(const Mat &A, Mat &L) {
  const Index n = A.rows();
  for (Index j = 0; j < n; ++j) {
    double s = A(j, j);
    for (Index k = 0; k < j; ++k) s -= L(j, k) * L(j, k);
    const double d = std::sqrt(s);
    L(j, j) = d;
    for (Index i = j + 1; i < n; ++i) {
      double x = A(i, j);
      for (Index k = 0; k < j; ++k) x -= L(i, k) * L(j, k);
      L(i, j) = x / d;
    }
  }
}

// x <- A^-1 x with L from cholesky(A).
template <class V>
inline void cholesky_solve(const Mat &L, V &&x) {
  const Index n = L.rows();
  for (Index i = 0; i < n; ++i) {
    double s = x(i);
    for (Index k = 0; k < i; ++k) s -= L(i, k) * x(k);
    x(i) = s / L(i, i);
  }
  for (Index i = n - 1; i >= 0; --i) {
    double s = x(i);
    for (Index k = i + 1; k < n; ++k) s -= L(k, i) * x(k);
    x(i) = s / L(i, i);
  }
}

// A^-1 (whole) with L from cholesky(A), into out (n x n), column by column in place.
inline void cholesky_inverse(const Mat &L, Mat &out) {
  out.setIdentity();
  for (Index j = 0; j < L.rows(); ++j) cholesky_solve(L, out.col(j));
}

}  // namespace chain
