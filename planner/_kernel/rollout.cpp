// Compiled closed-loop rollout: the C++ twin of planner.simulator.simulate_batch (one run
// of the batch at a time), with the torque law of planner.controller.JtPDController
// .batch_torque and the stop rules of planner.simulator._Watch / EarlyStop.
//
// Per controller tick k (zero-order hold, h = dt / substeps):
//   J, p, R  <- LOCAL_WORLD_ALIGNED frame Jacobian and placement (base frame if not world)
//   e        <- [p_d - p ; log3(R_d R^T)] on the task rows (rotation_error_batch's formula)
//   tau      <- J^T (Kp e - Kd J v) [+ G(q)] [- d (I - J^+ J) v]
//   store q, v, tau; end the run at the divergence / early-stop tick exactly as _Watch
//   substeps x { v <- v + h ABA(q, v, tau);  q <- q + h v  (or pinocchio::integrate) }
// The reference (p_d, R_d per tick) is sampled in Python. The model is rebuilt here from
// its joints, placements and inertias, copied bit for bit by planner._kernel (revolute and
// prismatic joints only). Header-only Pinocchio: nothing links to libpinocchio_default.

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/SVD>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

namespace {

using Eigen::Index;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

struct Workspace {  // per-run buffers, so that a tick allocates nothing
  Mat J6, J;
  Vec e, Jv, F;
  Workspace(Index dim, Index nv)
      : J6(Mat::Zero(6, nv)), J(dim, nv), e(dim), Jv(dim), F(dim) {}
};

struct Kernel {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::FrameIndex frame = 0;
  bool world = true, gravity = true, stop = false;
  Mat3 base_R;  // base frame placement in the world
  Vec3 base_t;
  std::vector<Index> rows;  // task rows of [position; rotation], increasing
  Vec kp, kd, v_blowup, lower, upper, velocity, effort;
  std::vector<Index> q_index;  // configuration index of each position-limited DOF
  double null_damping = 0.0, h = 0.0;
  int substeps = 1;
};

// log3(E) as planner.controller.rotation_error_batch computes it.
Vec3 rotation_error(const Mat3 &E) {
  Vec3 w(E(2, 1) - E(1, 2), E(0, 2) - E(2, 0), E(1, 0) - E(0, 1));
  const double nw = std::sqrt(w(0) * w(0) + w(1) * w(1) + w(2) * w(2));
  const double theta = std::atan2(0.5 * nw, (E(0, 0) + E(1, 1) + E(2, 2) - 1.0) * 0.5);
  if (!(theta < M_PI - 1e-3)) return pinocchio::log3(E);
  return w * (theta / std::max(nw, 1e-300));
}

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

// Eq. 2 at one tick (JtPDController.batch_torque for one row). J6 must hold zeros in the
// columns of the joints that do not move the frame (they are never written).
void torque(Kernel &K, const Vec &q, const Vec &v, const double *p_d, const double *R_d,
            Workspace &w, Vec &tau) {
  const Index dim = Index(K.rows.size());
  pinocchio::computeFrameJacobian(K.model, K.data, q, K.frame, pinocchio::LOCAL_WORLD_ALIGNED,
                                  w.J6);
  const pinocchio::SE3 &oMf = K.data.oMf[K.frame];
  Vec3 p = oMf.translation();
  Mat3 R = oMf.rotation();
  if (!K.world) {
    const Mat3 Rt = K.base_R.transpose();
    w.J6.topRows<3>() = (Rt * w.J6.topRows<3>()).eval();
    w.J6.bottomRows<3>() = (Rt * w.J6.bottomRows<3>()).eval();
    p = Rt * (p - K.base_t);
    R = Rt * R;
  }
  Eigen::Matrix<double, 6, 1> e6;
  e6.head<3>() = Eigen::Map<const Vec3>(p_d) - p;
  if (K.rows.back() >= 3)
    e6.tail<3>() = rotation_error(Eigen::Map<const RowMat3>(R_d) * R.transpose());
  for (Index i = 0; i < dim; ++i) {
    w.J.row(i) = w.J6.row(K.rows[i]);
    w.e(i) = e6(K.rows[i]);
  }
  w.Jv.noalias() = w.J * v;
  w.F = K.kp.cwiseProduct(w.e) - K.kd.cwiseProduct(w.Jv);
  tau.noalias() = w.J.transpose() * w.F;
  if (K.gravity) tau += pinocchio::computeGeneralizedGravity(K.model, K.data, q);
  if (K.null_damping > 0.0)
    tau -= K.null_damping * ((Mat::Identity(v.size(), v.size()) - pinv(w.J) * w.J) * v);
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

// One run of n ticks from rest at q0; writes rows 0..end of Q (n x nq), V, T (n x nv).
Outcome rollout(Kernel &K, const double *P_d, const double *R_d, const double *q0, long n,
                long motion_end, double *Q, double *V, double *T) {
  const Index nq = K.model.nq, nv = K.model.nv;
  const bool euclidean = nq == nv;
  Vec q = Eigen::Map<const Vec>(q0, nq), v = Vec::Zero(nv), tau(nv), qn(nq), a(nv);
  Workspace w(Index(K.rows.size()), nv);
  long k_div = -1, k_viol = -1;
  Outcome out{n - 1, false, false};
  for (long k = 0; k < n; ++k) {
    torque(K, q, v, P_d + 3 * k, R_d + 9 * k, w, tau);
    Eigen::Map<Vec>(Q + k * nq, nq) = q;
    Eigen::Map<Vec>(V + k * nv, nv) = v;
    Eigen::Map<Vec>(T + k * nv, nv) = tau;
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
    for (int s = 0; s < K.substeps; ++s) {
      v += K.h * pinocchio::aba(K.model, K.data, q, v, tau);
      if (euclidean) {
        q += K.h * v;
      } else {
        a = K.h * v;
        pinocchio::integrate(K.model, q, a, qn);
        q = qn;
      }
    }
  }
  return out;
}

// ---- Python glue -------------------------------------------------------------------

struct Buffer {  // a contiguous float64 / int64 buffer argument
  Py_buffer view{};
  ~Buffer() {
    if (view.obj) PyBuffer_Release(&view);
  }
  Py_ssize_t size(Py_ssize_t item) const { return view.len / item; }
};

Vec to_vec(const Buffer &b) {
  return Eigen::Map<const Vec>(static_cast<const double *>(b.view.buf), b.size(8));
}

std::vector<Index> to_index(const Buffer &b) {
  const auto *p = static_cast<const long long *>(b.view.buf);
  return std::vector<Index>(p, p + b.size(8));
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
  default: throw std::invalid_argument("unsupported joint kind");
  }
}

// The model: per joint kind, axis (3), parent, placement (12), inertia (mass, lever, 3 x 3);
// armature, gravity (linear, angular); the controlled frame's parent joint and placement.
void build_model(Kernel &K, const Buffer &kinds, const Buffer &axes, const Buffer &parents,
                 const Buffer &placements, const Buffer &inertias, const Buffer &armature,
                 const Buffer &gravity, unsigned long frame_parent, const Buffer &frame) {
  const auto *kind = static_cast<const long long *>(kinds.view.buf);
  const auto *parent = static_cast<const long long *>(parents.view.buf);
  const auto *axis = static_cast<const double *>(axes.view.buf);
  const auto *M = static_cast<const double *>(placements.view.buf);
  const auto *Y = static_cast<const double *>(inertias.view.buf);
  const Py_ssize_t nj = kinds.size(8);
  if (axes.size(8) != 3 * nj || parents.size(8) != nj || placements.size(8) != 12 * nj ||
      inertias.size(8) != 13 * nj || gravity.size(8) != 6 || frame.size(8) != 12)
    throw std::invalid_argument("inconsistent model arrays");
  pinocchio::Model &model = K.model;
  for (Py_ssize_t j = 0; j < nj; ++j) {
    const auto id = model.addJoint(pinocchio::JointIndex(parent[j]),
                                   joint_model(kind[j], Eigen::Map<const Vec3>(axis + 3 * j)),
                                   to_se3(M + 12 * j), "joint" + std::to_string(j + 1));
    const double *y = Y + 13 * j;
    model.inertias[id] = pinocchio::Inertia(y[0], Eigen::Map<const Vec3>(y + 1),
                                            Mat3(Eigen::Map<const RowMat3>(y + 4)));
  }
  if (armature.size(8) != model.nv) throw std::invalid_argument("armature size");
  model.armature = to_vec(armature);
  model.gravity = pinocchio::Motion(Eigen::Matrix<double, 6, 1>(to_vec(gravity)));
  K.frame = model.addFrame(pinocchio::Frame("controlled", pinocchio::JointIndex(frame_parent),
                                            to_se3(static_cast<const double *>(frame.view.buf)),
                                            pinocchio::OP_FRAME),
                           false);
  K.data = pinocchio::Data(model);
}

PyObject *make(PyObject *, PyObject *args) {
  unsigned long frame_parent;
  int world, gravity, stop, substeps;
  double null_damping, h;
  Buffer kinds, axes, parents, placements, inertias, armature, g, frame;
  Buffer base, rows, kp, kd, blowup, qidx, lower, upper, velocity, effort;
  if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*ky*py*y*y*y*dpy*py*y*y*y*y*di", &kinds.view,
                        &axes.view, &parents.view, &placements.view, &inertias.view,
                        &armature.view, &g.view, &frame_parent, &frame.view, &world,
                        &base.view, &rows.view, &kp.view, &kd.view, &null_damping, &gravity,
                        &blowup.view, &stop, &qidx.view, &lower.view, &upper.view,
                        &velocity.view, &effort.view, &h, &substeps))
    return nullptr;
  auto *K = new Kernel();
  try {
    build_model(*K, kinds, axes, parents, placements, inertias, armature, g, frame_parent,
                frame);
    K->world = world;
    const pinocchio::SE3 b = to_se3(static_cast<const double *>(base.view.buf));
    K->base_R = b.rotation();
    K->base_t = b.translation();
    K->rows = to_index(rows);
    K->kp = to_vec(kp);
    K->kd = to_vec(kd);
    K->null_damping = null_damping;
    K->gravity = gravity;
    K->v_blowup = to_vec(blowup);
    K->stop = stop;
    K->q_index = to_index(qidx);
    K->lower = to_vec(lower);
    K->upper = to_vec(upper);
    K->velocity = to_vec(velocity);
    K->effort = to_vec(effort);
    K->h = h;
    K->substeps = substeps;
    const Index nv = K->model.nv;
    if (base.size(8) != 12 || K->rows.empty() || K->kp.size() != Index(K->rows.size()) ||
        K->kd.size() != K->kp.size() || K->v_blowup.size() != nv || K->velocity.size() != nv ||
        K->effort.size() != nv || K->lower.size() != Index(K->q_index.size()) ||
        K->upper.size() != K->lower.size() || substeps < 1)
      throw std::invalid_argument("inconsistent kernel parameters");
    return PyCapsule_New(K, "planner.rollout.Kernel", destroy);
  } catch (const std::exception &exc) {
    delete K;
    PyErr_SetString(PyExc_ValueError, exc.what());
    return nullptr;
  }
}

PyObject *run(PyObject *, PyObject *args) {
  PyObject *capsule;
  long n, motion_end;
  Buffer p_d, R_d, q0, Q, V, T;
  if (!PyArg_ParseTuple(args, "Oy*y*y*llw*w*w*", &capsule, &p_d.view, &R_d.view, &q0.view, &n,
                        &motion_end, &Q.view, &V.view, &T.view))
    return nullptr;
  auto *K = static_cast<Kernel *>(PyCapsule_GetPointer(capsule, "planner.rollout.Kernel"));
  if (!K) return nullptr;
  const Py_ssize_t nq = K->model.nq, nv = K->model.nv;
  if (n < 1 || p_d.size(8) < 3 * n || R_d.size(8) < 9 * n || q0.size(8) != nq ||
      Q.size(8) < n * nq || V.size(8) < n * nv || T.size(8) < n * nv) {
    PyErr_SetString(PyExc_ValueError, "rollout buffers have the wrong size");
    return nullptr;
  }
  Outcome o{};
  std::string error;
  Py_BEGIN_ALLOW_THREADS;
  try {
    o = rollout(*K, static_cast<const double *>(p_d.view.buf),
                static_cast<const double *>(R_d.view.buf),
                static_cast<const double *>(q0.view.buf), n, motion_end,
                static_cast<double *>(Q.view.buf), static_cast<double *>(V.view.buf),
                static_cast<double *>(T.view.buf));
  } catch (const std::exception &exc) {
    error = exc.what();
  }
  Py_END_ALLOW_THREADS;
  if (!error.empty()) {
    PyErr_SetString(PyExc_RuntimeError, error.c_str());
    return nullptr;
  }
  return Py_BuildValue("lOO", o.end, o.diverged ? Py_True : Py_False,
                       o.stopped ? Py_True : Py_False);
}

PyMethodDef methods[] = {
    {"make", make, METH_VARARGS, "Build a rollout kernel for one robot and controller."},
    {"run", run, METH_VARARGS, "One closed-loop run: (end tick, diverged, stopped)."},
    {nullptr, nullptr, 0, nullptr}};

PyModuleDef module = {PyModuleDef_HEAD_INIT, "_rollout",
                      "Compiled closed-loop rollouts (see planner._kernel).", -1, methods};

}  // namespace

PyMODINIT_FUNC PyInit__rollout() { return PyModule_Create(&module); }
