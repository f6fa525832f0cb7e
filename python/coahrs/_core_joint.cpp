// The joint part of coahrs._core / coahrs._core_f: CoahrsJointHeading and CoahrsChain
// (core/include/coahrs/joint_heading.h, chain.h). Registered by _core.cpp's module (bind_joint).
//
// Parameters travel as dicts keyed by the CoahrsJointParams field names ("type" as 0/1/2, the
// axes as 3 values); the batch calls take C-contiguous arrays of the core's type and release the
// GIL. The user-facing wrappers are coahrs.JointHeading and coahrs.body's chain functions.

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <cstring>
#include <initializer_list>
#include <optional>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

extern "C" {
#include "coahrs/chain.h"
#include "coahrs/joint_heading.h"
}

namespace nb = nanobind;
using namespace nb::literals;

#ifdef COAHRS_USE_FLOAT
#define COAHRS_JOINT_NS coahrs_joint_binding_f
#define COAHRS_BINDING_NS coahrs_binding_f
#else
#define COAHRS_JOINT_NS coahrs_joint_binding_d
#define COAHRS_BINDING_NS coahrs_binding_d
#endif

namespace COAHRS_BINDING_NS {
// from _core.cpp: the observer parameters from a dict over a base set
CoahrsParams params_from(nb::handle obj, const CoahrsParams &base);
void bind_joint(nb::module_ &m);
} // namespace COAHRS_BINDING_NS

namespace COAHRS_JOINT_NS {

using real = coahrs_real;
using RealIn = nb::ndarray<const real, nb::c_contig, nb::device::cpu>;
using RealOut = nb::ndarray<nb::numpy, real>;
using FlagOut = nb::ndarray<nb::numpy, uint32_t>;

struct Scalar {
    const char *name;
    size_t offset;
};

#define JF(f) {#f, offsetof(CoahrsJointParams, f)}
const Scalar kJointScalars[] = {
    JF(axis_angle), JF(constraint_sigma), JF(constraint_corr_time), JF(heading_noise), JF(rate_noise),
    JF(rate_max), JF(initial_rate_sigma), JF(acquire_tau), JF(acquire_min_time), JF(acquire_period),
    JF(acquire_ratio), JF(acquire_min_step), JF(mag_sigma), JF(mag_corr_time), JF(residual_tau),
    JF(residual_limit), JF(min_weight), JF(axes_window_tau), JF(axes_ready_sigma),
};
#undef JF

[[noreturn]] void value_error(const std::string &msg) { throw nb::value_error(msg.c_str()); }

double to_double(nb::handle v, const std::string &name) {
    const double x = PyFloat_AsDouble(v.ptr());
    if (x == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        value_error(name + " must be a number, got " + nb::cast<std::string>(nb::repr(v)));
    }
    return x;
}

real *scalar_at(CoahrsJointParams &p, const Scalar &s) {
    return reinterpret_cast<real *>(reinterpret_cast<char *>(&p) + s.offset);
}

CoahrsJointParams joint_params_from(nb::handle obj) {
    CoahrsJointParams p = coahrs_joint_params_default;
    if (obj.is_none()) {
        return p;
    }
    if (!nb::isinstance<nb::dict>(obj)) {
        throw nb::type_error("joint params must be a dict (or None for the defaults)");
    }
    for (auto item : nb::borrow<nb::dict>(obj)) {
        const std::string key = nb::cast<std::string>(nb::str(item.first));
        nb::handle v = item.second;
        if (key == "type") {
            p.type = static_cast<CoahrsJointType>(static_cast<int>(to_double(v, key)));
        } else if (key == "estimate_axes") {
            p.estimate_axes = static_cast<int>(to_double(v, key));
        } else if (key == "parent_axis" || key == "child_axis") {
            real *dst = key == "parent_axis" ? p.parent_axis : p.child_axis;
            nb::sequence seq = nb::borrow<nb::sequence>(v);
            if (nb::len(seq) != 3) {
                value_error(key + " must have 3 values");
            }
            for (size_t i = 0; i < 3; ++i) {
                dst[i] = static_cast<real>(to_double(seq[i], key));
            }
        } else {
            bool found = false;
            for (const Scalar &s : kJointScalars) {
                if (key == s.name) {
                    *scalar_at(p, s) = static_cast<real>(to_double(v, key));
                    found = true;
                }
            }
            if (!found) {
                value_error("unknown joint parameter '" + key + "'");
            }
        }
    }
    const CoahrsParamCheck c = coahrs_joint_params_check(&p);
    if (c.status != COAHRS_OK) {
        value_error(std::string(c.name) + " must be in [" + std::to_string(c.min) + ", " + std::to_string(c.max) +
                    "], got " + std::to_string(c.value));
    }
    return p;
}

nb::dict joint_params_to_dict(const CoahrsJointParams &p) {
    nb::dict d;
    d["type"] = static_cast<int>(p.type);
    d["estimate_axes"] = p.estimate_axes;
    d["parent_axis"] = nb::make_tuple(static_cast<double>(p.parent_axis[0]), static_cast<double>(p.parent_axis[1]),
                                      static_cast<double>(p.parent_axis[2]));
    d["child_axis"] = nb::make_tuple(static_cast<double>(p.child_axis[0]), static_cast<double>(p.child_axis[1]),
                                     static_cast<double>(p.child_axis[2]));
    CoahrsJointParams copy = p;
    for (const Scalar &s : kJointScalars) {
        d[s.name] = static_cast<double>(*scalar_at(copy, s));
    }
    return d;
}

#define JS(f) {#f, offsetof(CoahrsJointState, f)}
const Scalar kStateScalars[] = {
    JS(delta), JS(rate), JS(p00), JS(p01), JS(p11), JS(cost_weight), JS(acquire_elapsed), JS(residual),
    JS(sign_evidence), JS(sign_weight), JS(child_sign), JS(settled_time), JS(cos_angle), JS(angle),
};
#undef JS

nb::dict state_to_dict(const CoahrsJointState &s) {
    nb::dict d;
    CoahrsJointState copy = s;
    for (const Scalar &f : kStateScalars) {
        d[f.name] = static_cast<double>(*reinterpret_cast<real *>(reinterpret_cast<char *>(&copy) + f.offset));
    }
    nb::list cost;
    for (int i = 0; i < 6; ++i) {
        cost.append(static_cast<double>(s.cost[i]));
    }
    d["cost"] = cost;
    d["parent_axis"] = nb::make_tuple(static_cast<double>(s.parent_axis[0]), static_cast<double>(s.parent_axis[1]),
                                      static_cast<double>(s.parent_axis[2]));
    d["child_axis"] = nb::make_tuple(static_cast<double>(s.child_axis[0]), static_cast<double>(s.child_axis[1]),
                                     static_cast<double>(s.child_axis[2]));
    d["axes_known"] = s.axes_known;
    d["initialised"] = s.initialised;
    d["acquired"] = s.acquired;
    return d;
}

void state_from_dict(CoahrsJointState &s, nb::handle obj) {
    nb::dict d = nb::borrow<nb::dict>(obj);
    for (const Scalar &f : kStateScalars) {
        if (d.contains(f.name)) {
            *reinterpret_cast<real *>(reinterpret_cast<char *>(&s) + f.offset) =
                static_cast<real>(to_double(d[f.name], f.name));
        }
    }
    if (d.contains("cost")) {
        nb::sequence c = nb::borrow<nb::sequence>(d["cost"]);
        for (size_t i = 0; i < 6; ++i) {
            s.cost[i] = static_cast<real>(to_double(c[i], "cost"));
        }
    }
    for (const char *key : {"parent_axis", "child_axis"}) {
        if (d.contains(key)) {
            nb::sequence c = nb::borrow<nb::sequence>(d[key]);
            real *dst = std::string(key) == "parent_axis" ? s.parent_axis : s.child_axis;
            for (size_t i = 0; i < 3; ++i) {
                dst[i] = static_cast<real>(to_double(c[i], key));
            }
        }
    }
    if (d.contains("axes_known")) {
        s.axes_known = static_cast<int>(to_double(d["axes_known"], "axes_known"));
    }
    if (d.contains("initialised")) {
        s.initialised = static_cast<int>(to_double(d["initialised"], "initialised"));
    }
    if (d.contains("acquired")) {
        s.acquired = static_cast<int>(to_double(d["acquired"], "acquired"));
    }
}

template <typename A>
void need_shape(const A &a, const char *name, size_t n, size_t cols) {
    const bool ok = cols ? (a.ndim() == 2 && a.shape(0) == n && a.shape(1) == cols) : (a.ndim() == 1 && a.shape(0) == n);
    if (!ok) {
        value_error(std::string(name) + " has the wrong shape");
    }
}

// A new NumPy array of `shape` that owns its buffer (freed with the array): the outputs of the
// batch calls, filled by the core with the GIL released.
template <typename T>
nb::ndarray<nb::numpy, T> owned(std::initializer_list<size_t> shape) {
    size_t count = 1;
    for (size_t d : shape) {
        count *= d;
    }
    T *data = new T[count ? count : 1];
    nb::capsule owner(data, [](void *p) noexcept { delete[] static_cast<T *>(p); });
    return nb::ndarray<nb::numpy, T>(data, shape, owner);
}

struct PyJointHeading {
    CoahrsJointHeading jh;
};

// The chain and a 2-DoF axes fit for each 2-DoF joint with estimate_axes (coahrs_chain_update_fitting).
struct PyChain {
    CoahrsChain chain;
    std::vector<CoahrsTwoDofAxes> fits;
};

// A fit's result as a dict (angles in rad; the core's "no estimate" REAL_MAX as inf).
nb::dict fit_to_dict(const CoahrsTwoDofFit &f) {
    auto big = [](real v) { return v >= COAHRS_REAL_MAX ? INFINITY : static_cast<double>(v); };
    nb::dict d;
    d["parent_axis"] = nb::make_tuple(static_cast<double>(f.parent_axis[0]), static_cast<double>(f.parent_axis[1]),
                                      static_cast<double>(f.parent_axis[2]));
    d["child_axis"] = nb::make_tuple(static_cast<double>(f.child_axis[0]), static_cast<double>(f.child_axis[1]),
                                     static_cast<double>(f.child_axis[2]));
    d["heading_offset"] = static_cast<double>(f.heading_offset);
    d["axes_angle"] = static_cast<double>(f.axes_angle);
    d["orientation_residual_rms"] = static_cast<double>(f.orientation_residual_rms);
    d["rate_residual_rms"] = static_cast<double>(f.rate_residual_rms);
    d["excitation"] = static_cast<double>(f.excitation);
    d["residual_axis_tilt"] = big(f.residual_axis_tilt);
    d["axis_std_parent"] = big(f.axis_std_parent);
    d["axis_std_child"] = big(f.axis_std_child);
    d["samples_used"] = f.samples_used;
    d["problems"] = f.problems;
    return d;
}

struct PyHingeAxes {
    CoahrsHingeAxes ha;
};

#define HF(f) {#f, offsetof(CoahrsHingeAxesParams, f)}
const Scalar kHingeAxesScalars[] = {
    HF(window_tau), HF(solve_period), HF(min_time), HF(ready_sigma), HF(corr_time), HF(rate_floor),
    HF(mismatch_ratio), HF(mismatch_time), HF(ambiguity_ratio),
};
#undef HF

CoahrsHingeAxesParams hinge_axes_params_from(nb::handle obj) {
    CoahrsHingeAxesParams p = coahrs_hinge_axes_params_default;
    if (obj.is_none()) {
        return p;
    }
    if (!nb::isinstance<nb::dict>(obj)) {
        throw nb::type_error("hinge axes params must be a dict (or None for the defaults)");
    }
    for (auto item : nb::borrow<nb::dict>(obj)) {
        const std::string key = nb::cast<std::string>(nb::str(item.first));
        bool found = false;
        for (const Scalar &f : kHingeAxesScalars) {
            if (key == f.name) {
                *reinterpret_cast<real *>(reinterpret_cast<char *>(&p) + f.offset) =
                    static_cast<real>(to_double(item.second, key));
                found = true;
            }
        }
        if (!found) {
            value_error("unknown hinge axes parameter '" + key + "'");
        }
    }
    const CoahrsParamCheck c = coahrs_hinge_axes_params_check(&p);
    if (c.status != COAHRS_OK) {
        value_error(std::string(c.name) + " must be in (0, " + std::to_string(c.max) + "], got " +
                    std::to_string(c.value));
    }
    return p;
}

nb::tuple vec3(const real *v) {
    return nb::make_tuple(static_cast<double>(v[0]), static_cast<double>(v[1]), static_cast<double>(v[2]));
}

} // namespace COAHRS_JOINT_NS

namespace COAHRS_BINDING_NS {

void bind_joint(nb::module_ &m) {
    using namespace COAHRS_JOINT_NS;
    m.attr("JOINT_HINGE") = static_cast<int>(COAHRS_JOINT_HINGE);
    m.attr("JOINT_2DOF") = static_cast<int>(COAHRS_JOINT_2DOF);
    m.attr("JOINT_BALL") = static_cast<int>(COAHRS_JOINT_BALL);
    m.attr("JOINT_FLAG_CONSTRAINED") = static_cast<uint32_t>(COAHRS_JOINT_FLAG_CONSTRAINED);
    m.attr("JOINT_FLAG_ACQUIRED") = static_cast<uint32_t>(COAHRS_JOINT_FLAG_ACQUIRED);
    m.attr("JOINT_FLAG_JUMPED") = static_cast<uint32_t>(COAHRS_JOINT_FLAG_JUMPED);
    m.attr("JOINT_FLAG_MAG_USED") = static_cast<uint32_t>(COAHRS_JOINT_FLAG_MAG_USED);
    m.attr("JOINT_FLAG_MISMATCH") = static_cast<uint32_t>(COAHRS_JOINT_FLAG_MISMATCH);
    m.attr("JOINT_FLAG_SIGN_FLIPPED") = static_cast<uint32_t>(COAHRS_JOINT_FLAG_SIGN_FLIPPED);
    m.attr("JOINT_FLAG_AXES_ESTIMATED") = static_cast<uint32_t>(COAHRS_JOINT_FLAG_AXES_ESTIMATED);
    m.attr("HINGE_AXES_SOLVED") = static_cast<uint32_t>(COAHRS_HINGE_AXES_SOLVED);
    m.attr("HINGE_AXES_READY") = static_cast<uint32_t>(COAHRS_HINGE_AXES_READY);
    m.attr("HINGE_AXES_MISMATCH") = static_cast<uint32_t>(COAHRS_HINGE_AXES_MISMATCH);
    m.def("default_hinge_axes_params", []() {
        nb::dict d;
        CoahrsHingeAxesParams p = coahrs_hinge_axes_params_default;
        for (const Scalar &f : kHingeAxesScalars) {
            d[f.name] = static_cast<double>(*reinterpret_cast<real *>(reinterpret_cast<char *>(&p) + f.offset));
        }
        return d;
    }, "The default hinge axes estimator parameters (coahrs_hinge_axes_params_default) as a dict.");

    nb::class_<PyHingeAxes>(m, "HingeAxes", "A hinge's axes on the fly from two gyroscopes (C CoahrsHingeAxes).")
        .def(
            "__init__",
            [](PyHingeAxes *self, nb::handle params) {
                const CoahrsHingeAxesParams p = hinge_axes_params_from(params);
                new (self) PyHingeAxes();
                (void)coahrs_hinge_axes_init(&self->ha, &p);
            },
            "params"_a.none() = nb::none())
        .def("reset", [](PyHingeAxes &self) { coahrs_hinge_axes_reset(&self.ha); })
        .def("get_state",
             [](PyHingeAxes &self) {
                 return nb::bytes(reinterpret_cast<const char *>(&self.ha.state), sizeof(CoahrsHingeAxesState));
             })
        .def(
            "set_state",
            [](PyHingeAxes &self, nb::bytes blob) {
                if (blob.size() != sizeof(CoahrsHingeAxesState)) {
                    value_error("a hinge axes state of another build");
                }
                std::memcpy(&self.ha.state, blob.c_str(), sizeof(CoahrsHingeAxesState));
            },
            "state"_a)
        .def(
            "update_batch",
            [](PyHingeAxes &self, RealIn gp, RealIn gc, RealIn dt) {
                const size_t n = gp.ndim() == 2 ? gp.shape(0) : 0;
                need_shape(gp, "gyr_parent", n, 3);
                need_shape(gc, "gyr_child", n, 3);
                need_shape(dt, "dt", n, 0);
                RealOut pa = owned<real>({n, 3}), ca = owned<real>({n, 3}), sg = owned<real>({n}),
                        fr = owned<real>({n});
                FlagOut flags = owned<uint32_t>({n});
                {
                    nb::gil_scoped_release release;
                    for (size_t i = 0; i < n; ++i) {
                        flags.data()[i] = coahrs_hinge_axes_update(&self.ha, gp.data() + 3 * i, gc.data() + 3 * i,
                                                                   dt.data()[i]);
                        for (size_t k = 0; k < 3; ++k) {
                            pa.data()[3 * i + k] = self.ha.state.parent_axis[k];
                            ca.data()[3 * i + k] = self.ha.state.child_axis[k];
                        }
                        sg.data()[i] = self.ha.state.sigma;
                        fr.data()[i] = self.ha.state.fit_residual;
                    }
                }
                return nb::make_tuple(pa, ca, sg, fr, flags);
            },
            "gyr_parent"_a, "gyr_child"_a, "dt"_a,
            "N samples of both gyroscopes (N, 3) rad/s and dt (N,) s. Returns (parent_axis (N, 3), child_axis (N, 3), "
            "sigma (N,) rad, fit_residual (N,), flags (N,) uint32) after each sample.");
    m.attr("CHAIN_MAX_SENSORS") = static_cast<int>(COAHRS_CHAIN_MAX_SENSORS);
    m.attr("TWO_DOF_MAX_ROWS") = static_cast<int>(COAHRS_TWO_DOF_MAX_ROWS);
    m.def("default_two_dof_axes_params", []() {
        const CoahrsTwoDofAxesParams &p = coahrs_two_dof_axes_params_default;
        nb::dict d;
        d["window_s"] = static_cast<double>(p.window_s);
        d["rate_hz"] = static_cast<double>(p.rate_hz);
        d["first_fit_s"] = static_cast<double>(p.first_fit_s);
        d["fit_period_s"] = static_cast<double>(p.fit_period_s);
        d["min_excitation"] = static_cast<double>(p.min_excitation);
        d["max_residual_tilt"] = static_cast<double>(p.max_residual_tilt);
        d["max_axis_std"] = static_cast<double>(p.max_axis_std);
        d["iterations"] = p.iterations;
        d["delta_sigma"] = static_cast<double>(p.delta_sigma);
        return d;
    }, "The default 2-DoF axes fit parameters (coahrs_two_dof_axes_params_default) as a dict.");
    m.def(
        "two_dof_axes_fit",
        [](RealIn rows, bool heading_offset, std::optional<std::array<double, 8>> start, int iterations) {
            const size_t n = rows.ndim() == 2 ? rows.shape(0) : 0;
            need_shape(rows, "rows", n, COAHRS_TWO_DOF_COLUMNS);
            CoahrsTwoDofFit from{}, out{};
            if (start) {
                for (size_t k = 0; k < 3; ++k) {
                    from.parent_axis[k] = static_cast<real>((*start)[k]);
                    from.child_axis[k] = static_cast<real>((*start)[3 + k]);
                }
                from.heading_offset = static_cast<real>((*start)[6]);
                from.axes_angle = static_cast<real>((*start)[7]);
            }
            std::vector<real> scratch(2 * n + 2);
            CoahrsTwoDofAxesParams p = coahrs_two_dof_axes_params_default;
            p.iterations = iterations;
            if (coahrs_two_dof_axes_params_check(&p).status != COAHRS_OK) {
                value_error("iterations must be in [1, 1000], got " + std::to_string(iterations));
            }
            {
                nb::gil_scoped_release release;
                (void)coahrs_two_dof_axes_fit(&p, rows.data(), n, heading_offset ? 1 : 0, start ? &from : nullptr,
                                              scratch.data(), &out);
            }
            return fit_to_dict(out);
        },
        "rows"_a, "heading_offset"_a, "start"_a.none() = nb::none(), "iterations"_a = 25,
        "The 2-DoF joint's axes fitted on rows (N, 14): gyr_parent, gyr_child (rad/s), quat_parent, quat_child; "
        "start: (parent_axis 3, child_axis 3, heading_offset rad, axes_angle rad) or None (the grid). A dict of "
        "the result (coahrs_two_dof_axes_fit; angles in rad, problems as COAHRS_TWO_DOF_* bits).");
    m.def("default_joint_params", []() { return joint_params_to_dict(coahrs_joint_params_default); },
          "The default joint parameters (coahrs_joint_params_default) as a dict.");

    nb::class_<PyJointHeading>(m, "JointHeading", "The heading offset through one joint (C CoahrsJointHeading).")
        .def(
            "set_axes",
            [](PyJointHeading &self, std::array<double, 3> jp, std::array<double, 3> jc, double axis_angle) {
                const real a[3] = {static_cast<real>(jp[0]), static_cast<real>(jp[1]), static_cast<real>(jp[2])};
                const real b[3] = {static_cast<real>(jc[0]), static_cast<real>(jc[1]), static_cast<real>(jc[2])};
                if (coahrs_joint_heading_set_axes(&self.jh, a, b, static_cast<real>(axis_angle)) != COAHRS_OK) {
                    value_error("parent_axis and child_axis must be finite and not zero, and a 2-DoF joint's "
                                "axis_angle (rad) within [0, pi]");
                }
            },
            "parent_axis"_a, "child_axis"_a, "axis_angle"_a = 1.5707963267948966)
        .def(
            "__init__",
            [](PyJointHeading *self, nb::handle params) {
                const CoahrsJointParams p = joint_params_from(params);
                new (self) PyJointHeading();
                (void)coahrs_joint_heading_init(&self->jh, &p);
            },
            "params"_a.none() = nb::none())
        .def_prop_ro("params", [](PyJointHeading &self) { return joint_params_to_dict(self.jh.params); })
        .def("reset", [](PyJointHeading &self) { coahrs_joint_heading_reset(&self.jh); })
        .def("get_state", [](PyJointHeading &self) { return state_to_dict(self.jh.state); })
        .def("set_state", [](PyJointHeading &self, nb::handle s) { state_from_dict(self.jh.state, s); }, "state"_a)
        .def(
            "update_batch",
            [](PyJointHeading &self, RealIn qp, RealIn qc, RealIn dt, RealIn target) {
                const size_t n = qp.ndim() == 2 ? qp.shape(0) : 0;
                need_shape(qp, "q_parent", n, 4);
                need_shape(qc, "q_child", n, 4);
                need_shape(dt, "dt", n, 0);
                need_shape(target, "delta_target", n, 0);
                RealOut delta = owned<real>({n}), residual = owned<real>({n}), sigma = owned<real>({n});
                FlagOut flags = owned<uint32_t>({n});
                {
                    nb::gil_scoped_release release;
                    for (size_t i = 0; i < n; ++i) {
                        const real t = target.data()[i];
                        flags.data()[i] = coahrs_joint_heading_update(&self.jh, qp.data() + 4 * i, qc.data() + 4 * i,
                                                                      dt.data()[i], std::isnan(t) ? nullptr : &t);
                        const CoahrsJointDiagnostics d = coahrs_joint_heading_diagnostics(&self.jh);
                        delta.data()[i] = d.delta;
                        residual.data()[i] = d.residual;
                        sigma.data()[i] = d.delta_sigma;
                    }
                }
                return nb::make_tuple(delta, flags, residual, sigma);
            },
            "q_parent"_a, "q_child"_a, "dt"_a, "delta_target"_a,
            "N samples: q_parent (N, 4) in the chain's heading, q_child (N, 4), dt (N,) s, delta_target (N,) "
            "rad (NaN: the fields do not agree). Returns (delta (N,) rad, flags (N,) uint32, residual (N,) rad, "
            "delta_sigma (N,) rad).");

    nb::class_<PyChain>(m, "Chain", "Sensors on a tree of joints, one step for all (C CoahrsChain).")
        .def(
            "__init__",
            [](PyChain *self, std::vector<int> parent, nb::handle sensor_params, nb::list joint_params,
               bool fit_two_dof_axes) {
                const int n = static_cast<int>(parent.size());
                if (n < 1 || n > COAHRS_CHAIN_MAX_SENSORS) {
                    value_error("a chain has 1 to " + std::to_string(COAHRS_CHAIN_MAX_SENSORS) + " sensors, got " +
                                std::to_string(n));
                }
                if (nb::len(joint_params) != parent.size()) {
                    value_error("joint_params must have one entry per sensor");
                }
                const CoahrsParams sp = params_from(sensor_params, coahrs_params_extended_default);
                std::vector<CoahrsJointParams> jp;
                for (size_t i = 0; i < parent.size(); ++i) {
                    jp.push_back(joint_params_from(joint_params[i]));
                }
                new (self) PyChain();
                const int rc = coahrs_chain_init(&self->chain, n, parent.data(), &sp, jp.data());
                if (rc != COAHRS_OK) {
                    value_error("coahrs_chain_init failed with status " + std::to_string(rc) +
                                " (parent indices must be -1 or below their own index)");
                }
                for (int i = 0; i < n; ++i) {
                    if (fit_two_dof_axes && parent[static_cast<size_t>(i)] >= 0 &&
                        jp[static_cast<size_t>(i)].type == COAHRS_JOINT_2DOF &&
                        jp[static_cast<size_t>(i)].estimate_axes) {
                        self->fits.emplace_back();
                        (void)coahrs_two_dof_axes_init(&self->fits.back(), nullptr, i);
                    }
                }
            },
            "parent"_a, "sensor_params"_a.none(), "joint_params"_a, "fit_two_dof_axes"_a = true,
            "fit_two_dof_axes: each 2-DoF joint with estimate_axes gets a CoahrsTwoDofAxes fit "
            "(coahrs_chain_update_fitting); False: its axes only from set_joint_axes.")
        .def("reset",
             [](PyChain &self) {
                 coahrs_chain_reset(&self.chain);
                 for (CoahrsTwoDofAxes &f : self.fits) {
                     coahrs_two_dof_axes_reset(&f);
                 }
             })
        .def(
            "set_joint_axes",
            [](PyChain &self, int sensor, std::array<double, 3> jp, std::array<double, 3> jc, double axis_angle) {
                const real a[3] = {static_cast<real>(jp[0]), static_cast<real>(jp[1]), static_cast<real>(jp[2])};
                const real b[3] = {static_cast<real>(jc[0]), static_cast<real>(jc[1]), static_cast<real>(jc[2])};
                if (coahrs_chain_set_joint_axes(&self.chain, sensor, a, b, static_cast<real>(axis_angle)) != COAHRS_OK) {
                    value_error("sensor " + std::to_string(sensor) + " has no hinge or 2-DoF joint to its parent, or "
                                "the axes are zero or not finite, or the 2-DoF axis_angle (rad) is outside [0, pi]");
                }
            },
            "sensor"_a, "parent_axis"_a, "child_axis"_a, "axis_angle"_a,
            "The axes of the joint to `sensor`'s parent from the next step on (coahrs_chain_set_joint_axes).")
        .def(
            "set_joint_delta",
            [](PyChain &self, int sensor, double delta, double sigma) {
                if (coahrs_chain_set_joint_delta(&self.chain, sensor, static_cast<real>(delta), static_cast<real>(sigma)) !=
                    COAHRS_OK) {
                    value_error("sensor " + std::to_string(sensor) + " has no hinge or 2-DoF joint to its parent, or "
                                "delta is not finite, or sigma is not a positive finite number (rad)");
                }
            },
            "sensor"_a, "delta"_a, "sigma"_a,
            "The joint's heading offset delta (rad) from outside, acquired now with standard deviation sigma (rad).")
        .def(
            "joint_axes",
            [](PyChain &self) {
                nb::list out;
                for (int i = 0; i < self.chain.n_sensors; ++i) {
                    const CoahrsJointHeading &j = self.chain.joint[i];
                    const CoahrsHingeAxes &a = self.chain.axes[i];
                    nb::dict d;
                    d["parent_axis"] = vec3(j.state.parent_axis);
                    d["child_axis"] = vec3(j.state.child_axis);
                    d["axes_known"] = j.state.axes_known;
                    d["estimate_axes"] = j.params.estimate_axes;
                    d["estimated_parent_axis"] = vec3(a.state.parent_axis);
                    d["estimated_child_axis"] = vec3(a.state.child_axis);
                    d["sigma"] = static_cast<double>(a.state.sigma);
                    for (const CoahrsTwoDofAxes &f : self.fits) {
                        if (f.sensor == i) {
                            // a 2-DoF fit's: the larger axis standard deviation of the fit in use
                            const real sp = f.state.fit.axis_std_parent, sc = f.state.fit.axis_std_child;
                            d["sigma"] = f.state.have_fit ? static_cast<double>(sp > sc ? sp : sc) : INFINITY;
                            d["fit"] = f.state.have_fit ? nb::object(fit_to_dict(f.state.fit)) : nb::none();
                            d["fits_refused"] = f.state.refused;
                        }
                    }
                    d["fit_residual"] = static_cast<double>(a.state.fit_residual);
                    d["ambiguity"] = static_cast<double>(a.state.ambiguity);
                    out.append(d);
                }
                return out;
            },
            "Each joint's axes in use now, and its on-the-fly estimator's latest (estimate_axes): a list of dicts.")
        .def(
            "get_state",
            [](PyChain &self) {
                nb::list joints;
                for (int i = 0; i < self.chain.n_sensors; ++i) {
                    joints.append(state_to_dict(self.chain.joint[i].state));
                }
                // the whole object as bytes: observers' states and the 2-DoF fits' windows included,
                // restored exactly
                std::string blob(reinterpret_cast<const char *>(&self.chain), sizeof(CoahrsChain));
                for (const CoahrsTwoDofAxes &f : self.fits) {
                    blob.append(reinterpret_cast<const char *>(&f.state), sizeof(CoahrsTwoDofAxesState));
                }
                return nb::make_tuple(nb::bytes(blob.data(), blob.size()), joints);
            })
        .def(
            "set_state",
            [](PyChain &self, nb::bytes blob) {
                if (blob.size() != sizeof(CoahrsChain) + self.fits.size() * sizeof(CoahrsTwoDofAxesState)) {
                    value_error("a chain state of another chain or build");
                }
                std::memcpy(&self.chain, blob.c_str(), sizeof(CoahrsChain));
                size_t at = sizeof(CoahrsChain);
                for (CoahrsTwoDofAxes &f : self.fits) {
                    std::memcpy(&f.state, blob.c_str() + at, sizeof(CoahrsTwoDofAxesState));
                    at += sizeof(CoahrsTwoDofAxesState);
                }
            },
            "state"_a)
        .def(
            "update_batch",
            [](PyChain &self, RealIn gyr, RealIn acc, std::optional<RealIn> mag, RealIn dt) {
                const size_t s = static_cast<size_t>(self.chain.n_sensors);
                const size_t n = gyr.ndim() == 3 ? gyr.shape(0) : 0;
                if (gyr.ndim() != 3 || gyr.shape(1) != s || gyr.shape(2) != 3) {
                    value_error("gyr must be shaped (N, n_sensors, 3)");
                }
                if (acc.ndim() != 3 || acc.shape(0) != n || acc.shape(1) != s || acc.shape(2) != 3) {
                    value_error("acc must be shaped like gyr");
                }
                if (mag && (mag->ndim() != 3 || mag->shape(0) != n || mag->shape(1) != s || mag->shape(2) != 3)) {
                    value_error("mag must be shaped like gyr");
                }
                need_shape(dt, "dt", n, 0);
                RealOut q = owned<real>({n, s, 4}), d = owned<real>({n, s}), r = owned<real>({n, s}),
                        sg = owned<real>({n, s});
                FlagOut jf = owned<uint32_t>({n, s}), sf = owned<uint32_t>({n, s});
                {
                    nb::gil_scoped_release release;
                    (void)coahrs_chain_update_batch_fitting(
                        &self.chain, self.fits.data(), static_cast<int>(self.fits.size()), gyr.data(), acc.data(),
                        mag ? mag->data() : nullptr, dt.data(), COAHRS_R(0.0), n, q.data(), d.data(), jf.data(),
                        sf.data(), r.data(), sg.data());
                }
                return nb::make_tuple(q, d, jf, sf, r, sg);
            },
            "gyr"_a, "acc"_a, "mag"_a.none(), "dt"_a,
            "N steps of every sensor: gyr, acc (N, n_sensors, 3), mag the same or None, dt (N,) s. Returns "
            "(quat (N, n_sensors, 4) in the chain's heading, delta (N, n_sensors) rad, joint_flags, sensor_flags "
            "(N, n_sensors) uint32, residual (N, n_sensors) rad, delta_sigma (N, n_sensors) rad).");
}

} // namespace COAHRS_BINDING_NS
