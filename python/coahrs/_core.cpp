// coahrs._core and coahrs._core_f: low-level nanobind binding of the C99 core.
//
// The same source builds two modules (top-level CMakeLists.txt): coahrs._core on the double
// precision core (coahrs_core) and coahrs._core_f on the single precision one (coahrs_core_f,
// COAHRS_USE_FLOAT). `real` below is the core's coahrs_real: double in _core, float in _core_f.
//
// This module mirrors the C API closely; the user-facing wrappers (coahrs.estimate,
// coahrs.Observer) live in the pure-Python package and are built on it.
//
//  * Parameters travel as dicts keyed by the CoahrsParams field names. Vectors may be given as
//    lists, tuples or arrays (k_sat/k_lin also as one scalar for all axes; mount_* as 9 values or
//    3x3, row-major); they come back as float64 arrays (in _core_f: the float values, exactly).
//  * Observer.update is the streaming call: its fast path takes C-contiguous float64 (or float32)
//    arrays and does no dict work; other array-likes go through numpy.ascontiguousarray.
//  * Observer.update_batch takes C-contiguous arrays of the core's type, float64 in _core and
//    float32 in _core_f (others are converted by nanobind), checks the shapes (ValueError naming
//    the argument) and releases the GIL around the C loop; its quat and gyr_bias outputs have the
//    core's type too. Several Observers may run update_batch in several threads at once (that is
//    what coahrs.estimate_many does); one Observer must not be used from two threads at once: a
//    call made while update_batch runs in another thread raises RuntimeError instead of racing.
//  * Small outputs (quat, state and parameter vectors, diagnostics) are float64 arrays in both
//    modules: a float converts to double exactly, so a state saved from _core_f restores bit for bit.

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <cctype>
#include <cstddef>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>
#include <optional>
#include <string>

extern "C" {
#include "coahrs/common.h"
#include "coahrs/lma.h"
#include "coahrs/observer.h"
#include "coahrs/quaternion.h"
}

namespace nb = nanobind;
using namespace nb::literals;

// A named namespace per precision: both modules may be loaded in one process.
#ifdef COAHRS_USE_FLOAT
#define COAHRS_BINDING_NS coahrs_binding_f
#define COAHRS_REAL_NAME "float32"
#else
#define COAHRS_BINDING_NS coahrs_binding_d
#define COAHRS_REAL_NAME "float64"
#endif

namespace COAHRS_BINDING_NS {

using real = coahrs_real;
using InArray = nb::ndarray<const double, nb::c_contig, nb::device::cpu>; // parameters, converted input
using RealArray = nb::ndarray<const real, nb::c_contig, nb::device::cpu>; // update_batch input

// ------------------------------------------------------------------------------------------------
// Small helpers
// ------------------------------------------------------------------------------------------------

[[noreturn]] void raise_value_error(const std::string &msg) { throw nb::value_error(msg.c_str()); }

template <typename Array>
std::string shape_str(const Array &a) {
    std::string s = "(";
    for (size_t i = 0; i < a.ndim(); ++i) {
        if (i) {
            s += ", ";
        }
        s += std::to_string(a.shape(i));
    }
    if (a.ndim() == 1) {
        s += ",";
    }
    return s + ")";
}

// A new 1-D float64 numpy array holding a copy of src[0:n]. Made by numpy.empty and filled through
// the buffer protocol: several times cheaper than exporting an owned ndarray (matters for .quat).
nb::object vec_out(const real *src, size_t n) {
    static PyObject *np_empty = nullptr; // one deliberate, never released reference
    if (np_empty == nullptr) {
        np_empty = nb::object(nb::module_::import_("numpy").attr("empty")).release().ptr();
    }
    nb::object arr = nb::steal(PyObject_CallOneArg(np_empty, nb::int_(n).ptr()));
    if (!arr.is_valid()) {
        throw nb::python_error();
    }
    Py_buffer view;
    if (PyObject_GetBuffer(arr.ptr(), &view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) != 0) {
        throw nb::python_error();
    }
    double *dst = static_cast<double *>(view.buf);
    for (size_t i = 0; i < n; ++i) {
        dst[i] = static_cast<double>(src[i]); // exact for float
    }
    PyBuffer_Release(&view);
    return arr;
}

// A new C-contiguous numpy array of shape (n,) (cols 0) or (n, cols), dtype `dtype`, from
// numpy.empty (or numpy.zeros); *data receives its buffer, valid while the array lives.
nb::object new_array(size_t n, size_t cols, const char *dtype, bool zero, void **data) {
    static PyObject *np_empty_fn = nullptr; // deliberate, never released references
    static PyObject *np_zeros_fn = nullptr;
    if (np_empty_fn == nullptr) {
        nb::module_ np = nb::module_::import_("numpy");
        np_empty_fn = nb::object(np.attr("empty")).release().ptr();
        np_zeros_fn = nb::object(np.attr("zeros")).release().ptr();
    }
    nb::object shape = cols ? nb::object(nb::make_tuple(n, cols)) : nb::object(nb::make_tuple(n));
    nb::object arr = nb::borrow(zero ? np_zeros_fn : np_empty_fn)(shape, nb::str(dtype));
    Py_buffer view;
    if (PyObject_GetBuffer(arr.ptr(), &view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) != 0) {
        throw nb::python_error();
    }
    *data = view.buf; // numpy never moves an array's data: the pointer outlives the view
    PyBuffer_Release(&view);
    return arr;
}

// Fast path for small input vectors: a C-contiguous float64 or float32 buffer of exactly n values
// (numpy arrays, array.array('d'), memoryviews) is copied directly (converted to real: in _core_f
// a float64 value is rounded to float as the C cast does). Anything else returns false.
bool try_read_buffer(PyObject *o, real *out, size_t n) {
    if (!PyObject_CheckBuffer(o)) {
        return false;
    }
    Py_buffer view;
    if (PyObject_GetBuffer(o, &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0) {
        PyErr_Clear();
        return false;
    }
    const char *f = view.format ? view.format : "B";
    if (*f == '<' || *f == '=' || *f == '@') {
        ++f; // native little-endian IEEE types on every platform we build for
    }
    const bool shape_ok = view.ndim == 1 && view.shape[0] == static_cast<Py_ssize_t>(n) && f[0] != '\0' && f[1] == '\0';
    const bool is_d = shape_ok && f[0] == 'd' && view.itemsize == static_cast<Py_ssize_t>(sizeof(double));
    const bool is_f = shape_ok && f[0] == 'f' && view.itemsize == static_cast<Py_ssize_t>(sizeof(float));
    if (is_d) {
        const double *src = static_cast<const double *>(view.buf);
        for (size_t i = 0; i < n; ++i) {
            out[i] = static_cast<real>(src[i]);
        }
    } else if (is_f) {
        const float *src = static_cast<const float *>(view.buf);
        for (size_t i = 0; i < n; ++i) {
            out[i] = static_cast<real>(src[i]);
        }
    }
    const bool ok = is_d || is_f;
    PyBuffer_Release(&view);
    return ok;
}

// Second fast path: a list or tuple of exactly n Python floats/ints.
bool try_read_sequence(PyObject *o, real *out, size_t n) {
    if (!(PyList_CheckExact(o) || PyTuple_CheckExact(o)) || PySequence_Fast_GET_SIZE(o) != static_cast<Py_ssize_t>(n)) {
        return false;
    }
    PyObject **items = PySequence_Fast_ITEMS(o);
    for (size_t i = 0; i < n; ++i) {
        PyObject *it = items[i];
        if (PyFloat_CheckExact(it)) {
            out[i] = static_cast<real>(PyFloat_AS_DOUBLE(it));
        } else if (PyLong_CheckExact(it)) {
            const double x = PyLong_AsDouble(it);
            if (x == -1.0 && PyErr_Occurred()) {
                PyErr_Clear();
                return false;
            }
            out[i] = static_cast<real>(x);
        } else {
            return false; // numpy scalars, strings, nested lists: the general path decides
        }
    }
    return true;
}

// Convert any array-like to a C-contiguous float64 array (ValueError naming the argument).
InArray to_array(nb::handle obj, const char *name) {
    InArray arr;
    if (nb::try_cast<InArray>(obj, arr, false)) {
        return arr;
    }
    nb::object converted;
    try {
        nb::module_ np = nb::module_::import_("numpy");
        converted = np.attr("ascontiguousarray")(obj, "dtype"_a = np.attr("float64"));
    } catch (nb::python_error &e) {
        raise_value_error(std::string(name) + ": cannot convert to a float64 array (" + e.what() + ")");
    }
    if (!nb::try_cast<InArray>(converted, arr, false)) {
        raise_value_error(std::string(name) + ": cannot convert to a float64 array");
    }
    return arr;
}

// Read exactly n values: shape (n,), or (3, 3) when n == 9 and allow_matrix.
void read_vec(nb::handle obj, const char *name, real *out, size_t n, bool allow_matrix = false) {
    if (try_read_buffer(obj.ptr(), out, n) || try_read_sequence(obj.ptr(), out, n)) {
        return;
    }
    InArray a = to_array(obj, name);
    const bool ok = (a.ndim() == 1 && a.shape(0) == n) ||
                    (allow_matrix && n == 9 && a.ndim() == 2 && a.shape(0) == 3 && a.shape(1) == 3);
    if (!ok) {
        raise_value_error(std::string(name) + " must have shape (" + std::to_string(n) + ",)" +
                          (allow_matrix && n == 9 ? " or (3, 3)" : "") + ", got " + shape_str(a));
    }
    const double *src = a.data();
    for (size_t i = 0; i < n; ++i) {
        out[i] = static_cast<real>(src[i]);
    }
}

double read_real(nb::handle v, const char *name) {
    const double x = PyFloat_AsDouble(v.ptr());
    if (x == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        raise_value_error(std::string(name) + " must be a real number, got " +
                          nb::cast<std::string>(nb::repr(v)));
    }
    return x;
}

long read_long(nb::handle v, const char *name) {
    PyObject *idx = PyNumber_Index(v.ptr());
    if (idx == nullptr) {
        PyErr_Clear();
        raise_value_error(std::string(name) + " must be an integer, got " + nb::cast<std::string>(nb::repr(v)));
    }
    int overflow = 0;
    const long x = PyLong_AsLongAndOverflow(idx, &overflow);
    Py_DECREF(idx);
    if (overflow || x > INT32_MAX || x < INT32_MIN) {
        raise_value_error(std::string(name) + " is out of range, got " + nb::cast<std::string>(nb::repr(v)));
    }
    return x;
}

// ------------------------------------------------------------------------------------------------
// Parameters <-> dict
// ------------------------------------------------------------------------------------------------

// The scalar parameters, described once here: name, offset, and how they travel (a real, a 0/1
// switch as a bool, an integer). Their ranges live in coahrs_params_check. frame, variant and the
// vectors (k_sat, k_lin, mount_*) take other forms and are handled by name.
enum class Kind { Real, Switch, Integer };

struct ScalarField {
    const char *name;
    size_t offset;
    Kind kind;
};

#define COAHRS_FIELD(f, kind) {#f, offsetof(CoahrsParams, f), Kind::kind}
const ScalarField kScalarFields[] = {
    COAHRS_FIELD(boundary_layer, Real),    COAHRS_FIELD(lma_lambda, Real),
    COAHRS_FIELD(lma_alpha, Real),         COAHRS_FIELD(lma_iterations, Integer),
    COAHRS_FIELD(mag_weight, Real),        COAHRS_FIELD(mag_inclination, Real),
    COAHRS_FIELD(mag_inclination_from_data, Switch),
    // extended variant
    COAHRS_FIELD(acc_filter_tau, Real),    COAHRS_FIELD(acc_rejection, Switch),
    COAHRS_FIELD(acc_rejection_norm, Real), COAHRS_FIELD(acc_rejection_gyr, Real),
    COAHRS_FIELD(bias_at_rest, Switch),    COAHRS_FIELD(rest_gyr_th, Real),
    COAHRS_FIELD(rest_acc_th, Real),       COAHRS_FIELD(rest_min_time, Real),
    COAHRS_FIELD(rest_filter_tau, Real),   COAHRS_FIELD(bias_rest_tau, Real),
    COAHRS_FIELD(bias_in_motion, Switch),  COAHRS_FIELD(bias_gain, Real), COAHRS_FIELD(bias_gain_head, Real),
    COAHRS_FIELD(bias_acc_tol, Real),      COAHRS_FIELD(bias_gyr_max, Real),
    COAHRS_FIELD(bias_max, Real),
    COAHRS_FIELD(warmup_k_lin_head, Real), COAHRS_FIELD(warmup_bias_gain_head, Real),
    COAHRS_FIELD(mag_rejection, Switch),
    COAHRS_FIELD(mag_norm_tol, Real),      COAHRS_FIELD(mag_dip_tol, Real),
    COAHRS_FIELD(mag_ref_tau, Real),       COAHRS_FIELD(mag_disturbed_gain, Real),
    COAHRS_FIELD(mag_recover_time, Real),  COAHRS_FIELD(mag_new_field_time, Real),
    COAHRS_FIELD(mag_hard_iron_tracking, Switch), COAHRS_FIELD(mag_hard_iron_tau, Real),
    COAHRS_FIELD(mag_hard_iron_min_spread, Real),
    COAHRS_FIELD(mag_hard_iron_max_error, Real), COAHRS_FIELD(mag_hard_iron_max_residual, Real),
    // both variants
    COAHRS_FIELD(gyr_range, Real),         COAHRS_FIELD(max_dt, Real),
    // the paper variant's initialisation phase
    COAHRS_FIELD(init_time, Real),
    COAHRS_FIELD(bias_sigma_motion, Real), COAHRS_FIELD(bias_forgetting_time, Real), COAHRS_FIELD(bias_sigma_init, Real),
    COAHRS_FIELD(acc_filter_tau_clean, Real), COAHRS_FIELD(acc_clean_tol, Real),
};
#undef COAHRS_FIELD

// The parameters that are not in kScalarFields.
const char *const kOtherParams[] = {"frame", "variant", "k_sat", "k_lin", "mount_gyr", "mount_acc", "mount_mag"};

template <typename T>
T *field_at(CoahrsParams &p, const ScalarField &f) {
    return reinterpret_cast<T *>(reinterpret_cast<char *>(&p) + f.offset);
}

const ScalarField *find_field(const std::string &key) {
    for (const ScalarField &f : kScalarFields) {
        if (key == f.name) {
            return &f;
        }
    }
    return nullptr;
}

// Every parameter name: those handled by name, then the table's.
nb::list param_names() {
    nb::list names;
    for (const char *n : kOtherParams) {
        names.append(n);
    }
    for (const ScalarField &f : kScalarFields) {
        names.append(f.name);
    }
    return names;
}

nb::dict params_to_dict(const CoahrsParams &p) {
    nb::dict d;
    d["frame"] = static_cast<int>(p.frame);
    d["variant"] = static_cast<int>(p.variant);
    d["k_sat"] = vec_out(p.k_sat, 3);
    d["k_lin"] = vec_out(p.k_lin, 3);
    d["mount_gyr"] = vec_out(p.mount_gyr, 9);
    d["mount_acc"] = vec_out(p.mount_acc, 9);
    d["mount_mag"] = vec_out(p.mount_mag, 9);
    CoahrsParams copy = p;
    for (const ScalarField &f : kScalarFields) {
        switch (f.kind) {
        case Kind::Real:
            d[f.name] = static_cast<double>(*field_at<real>(copy, f));
            break;
        case Kind::Switch:
            d[f.name] = *field_at<int>(copy, f) != 0;
            break;
        case Kind::Integer:
            d[f.name] = *field_at<int>(copy, f);
            break;
        }
    }
    return d;
}

void read_gains(nb::handle v, const char *name, real out[3]) {
    if (PyFloat_Check(v.ptr()) || PyLong_Check(v.ptr())) {
        out[0] = out[1] = out[2] = static_cast<real>(read_real(v, name)); // one gain for all axes
        return;
    }
    InArray a = to_array(v, name);
    if (a.ndim() == 0) {
        out[0] = out[1] = out[2] = static_cast<real>(a.data()[0]);
        return;
    }
    read_vec(v, name, out, 3);
}

// A 0/1 switch from a bool, an integer (range checked by coahrs_params_check) or a numpy bool.
int read_switch(nb::handle v, const char *name) {
    if (PyBool_Check(v.ptr())) {
        return v.ptr() == Py_True ? 1 : 0;
    }
    if (PyIndex_Check(v.ptr())) {
        return static_cast<int>(read_long(v, name));
    }
    const int t = PyObject_IsTrue(v.ptr()); // numpy.bool_ and friends
    if (t < 0) {
        PyErr_Clear();
        raise_value_error(std::string(name) + " must be a bool, got " + nb::cast<std::string>(nb::repr(v)));
    }
    return t;
}

// Override the fields of p named in the dict (unknown key: ValueError naming it).
void params_update(CoahrsParams &p, nb::handle obj) {
    if (obj.is_none()) {
        return;
    }
    if (!nb::isinstance<nb::dict>(obj)) {
        throw nb::type_error("params must be a dict (or None for the defaults)");
    }
    for (auto item : nb::borrow<nb::dict>(obj)) {
        nb::handle key_obj = item.first;
        nb::handle v = item.second;
        if (!nb::isinstance<nb::str>(key_obj)) {
            raise_value_error("parameter names must be strings, got " + nb::cast<std::string>(nb::repr(key_obj)));
        }
        const std::string key = nb::cast<std::string>(key_obj);
        const char *k = key.c_str();
        if (key == "frame") {
            if (nb::isinstance<nb::str>(v)) {
                std::string s = nb::cast<std::string>(v);
                for (auto &ch : s) {
                    ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
                }
                if (s == "NED") {
                    p.frame = COAHRS_FRAME_NED;
                } else if (s == "ENU") {
                    p.frame = COAHRS_FRAME_ENU;
                } else {
                    raise_value_error("frame must be 0/'NED' or 1/'ENU', got " + nb::cast<std::string>(nb::repr(v)));
                }
            } else {
                p.frame = static_cast<CoahrsFrame>(read_long(v, k)); // range checked by coahrs_params_check
            }
        } else if (key == "variant") {
            p.variant = static_cast<CoahrsVariant>(read_long(v, k)); // range checked by coahrs_params_check
        } else if (const ScalarField *f = find_field(key)) {
            switch (f->kind) {
            case Kind::Real:
                *field_at<real>(p, *f) = static_cast<real>(read_real(v, k));
                break;
            case Kind::Switch:
                *field_at<int>(p, *f) = read_switch(v, k);
                break;
            case Kind::Integer:
                *field_at<int>(p, *f) = static_cast<int>(read_long(v, k));
                break;
            }
        } else if (key == "k_sat") {
            read_gains(v, k, p.k_sat);
        } else if (key == "k_lin") {
            read_gains(v, k, p.k_lin);
        } else if (key == "mount_gyr") {
            read_vec(v, k, p.mount_gyr, 9, true);
        } else if (key == "mount_acc") {
            read_vec(v, k, p.mount_acc, 9, true);
        } else if (key == "mount_mag") {
            read_vec(v, k, p.mount_mag, 9, true);
        } else {
            const std::string known = nb::cast<std::string>(nb::str(", ").attr("join")(param_names()));
            raise_value_error("unknown parameter '" + key + "' (known: " + known + ")");
        }
    }
}

// coahrs_params_check; on failure ValueError("{name} must be in [{min}, {max}], got {value}").
void check_or_raise(const CoahrsParams &p) {
    const CoahrsParamCheck c = coahrs_params_check(&p);
    if (c.status == COAHRS_OK) {
        return;
    }
    const std::string name = c.name ? c.name : "params";
    const ScalarField *field = find_field(name);
    const bool is_int = name == "frame" || name == "variant" || (field != nullptr && field->kind != Kind::Real);
    auto num = [&](double x) -> nb::object {
        if (is_int && std::isfinite(x) && x == std::floor(x)) {
            return nb::int_(static_cast<long long>(x));
        }
        return nb::float_(x);
    };
    nb::str msg = nb::str("{} must be in [{:g}, {:g}], got {:g}").format(name, num(c.min), num(c.max), num(c.value));
    std::string s = msg.c_str();
    if (name.rfind("mount_", 0) == 0) {
        s += " (the rotation defect max(|M^T M - I|, |det M - 1|): the matrix must be a proper rotation)";
    }
    raise_value_error(s);
}

CoahrsParams params_from(nb::handle obj, const CoahrsParams &base) {
    CoahrsParams p = base;
    params_update(p, obj);
    check_or_raise(p);
    return p;
}

// ------------------------------------------------------------------------------------------------
// State <-> dict
// ------------------------------------------------------------------------------------------------

// State fields of the extended variant: name, offset, number of reals (scalars are n = 1 and
// travel as 1-element arrays so that every value is restored bit for bit).
struct StateVector {
    const char *name;
    size_t offset;
    size_t n;
};
// The keys are the names the fields had when CoahrsState was flat; the core now keeps each extension's
// state in a struct of its own (CoahrsState.bias, .acc_filter, .rest, .mag_monitor, .hard_iron), and
// the dict stays as it was.
#define COAHRS_STATE_FIELD(name, member, n) {name, offsetof(CoahrsState, member), n}
const StateVector kStateVectors[] = {
    COAHRS_STATE_FIELD("gyr_bias", bias.gyr, 3),
    COAHRS_STATE_FIELD("bias_rested", bias.rested, 1),
    COAHRS_STATE_FIELD("bias_p", bias.p, 9),
    COAHRS_STATE_FIELD("bias_r_lp", bias.r_lp, 12),
    COAHRS_STATE_FIELD("bias_rb_lp", bias.rb_lp, 4),
    COAHRS_STATE_FIELD("bias_wide_gyr", bias.wide_gyr, 3),
    COAHRS_STATE_FIELD("bias_wide_p", bias.wide_p, 9),
    COAHRS_STATE_FIELD("bias_wide", bias.wide, 1),
    COAHRS_STATE_FIELD("bias_rest_age", bias.rest_age, 1),
    COAHRS_STATE_FIELD("bias_back_gyr", bias.back_gyr, 3),
    COAHRS_STATE_FIELD("bias_mark_gyr", bias.mark_gyr, 3),
    COAHRS_STATE_FIELD("bias_mark_age", bias.mark_age, 1),
    COAHRS_STATE_FIELD("quat_gyr", acc_filter.quat_gyr, 4),
    COAHRS_STATE_FIELD("acc_lp", acc_filter.z, 9),
    COAHRS_STATE_FIELD("acc_filter_dt", acc_filter.dt, 1),
    COAHRS_STATE_FIELD("acc_filter_coef", acc_filter.coef, 5),
    COAHRS_STATE_FIELD("acc_warm_time", acc_filter.warm_time, 1),
    COAHRS_STATE_FIELD("start_time", start_time, 1),
    COAHRS_STATE_FIELD("acc_warm_n", acc_filter.warm_n, 1),
    COAHRS_STATE_FIELD("acc_warm_mean", acc_filter.warm_mean, 3),
    COAHRS_STATE_FIELD("acc_dev2", acc_filter.dev2, 1),
    COAHRS_STATE_FIELD("acc_tau_now", acc_filter.tau_now, 1),
    COAHRS_STATE_FIELD("rest_gyr_lp", rest.gyr_lp, 3),
    COAHRS_STATE_FIELD("rest_acc_lp", rest.acc_lp, 3),
    COAHRS_STATE_FIELD("rest_time", rest.time, 1),
    COAHRS_STATE_FIELD("rest_dev", rest.dev, 2),
    COAHRS_STATE_FIELD("rest_weight", rest.weight, 2),
    COAHRS_STATE_FIELD("acc_norm_ref", rest.acc_norm_ref, 1),
    COAHRS_STATE_FIELD("mag_norm_ref", mag_monitor.norm_ref, 1),
    COAHRS_STATE_FIELD("mag_dip_ref", mag_monitor.dip_ref, 1),
    COAHRS_STATE_FIELD("mag_cand_norm", mag_monitor.cand_norm, 1),
    COAHRS_STATE_FIELD("mag_cand_dip", mag_monitor.cand_dip, 1),
    COAHRS_STATE_FIELD("mag_cand_time", mag_monitor.cand_time, 1),
    COAHRS_STATE_FIELD("mag_ok_time", mag_monitor.ok_time, 1),
    COAHRS_STATE_FIELD("mag_warm_field", mag_monitor.warm_field, 3),
    COAHRS_STATE_FIELD("mag_hard_iron", hard_iron.offset, 3),
    COAHRS_STATE_FIELD("mag_hi_scale", hard_iron.scale, 1),
    COAHRS_STATE_FIELD("mag_hi_radius", hard_iron.radius, 1),
    COAHRS_STATE_FIELD("mag_hi_sums", hard_iron.sums, 15),
    COAHRS_STATE_FIELD("acc_elapsed", acc_elapsed, 1),
    COAHRS_STATE_FIELD("mag_elapsed", mag_elapsed, 1),
    COAHRS_STATE_FIELD("acc_interval", acc_interval, 1),
    COAHRS_STATE_FIELD("mag_interval", mag_interval, 1),
    COAHRS_STATE_FIELD("last_tilt_rate", last_tilt_rate, 1),
    COAHRS_STATE_FIELD("outage_tilt", outage_tilt, 1),
    COAHRS_STATE_FIELD("relevel_time", relevel_time, 1),
    COAHRS_STATE_FIELD("relevel_sum", relevel_sum, 3),
};
#undef COAHRS_STATE_FIELD

nb::dict state_to_dict(const CoahrsState &s) {
    nb::dict d;
    d["quat"] = vec_out(s.quat, 4);
    d["mag_ref"] = vec_out(s.mag_ref, 3);
    d["initialised"] = s.initialised != 0;
    d["mag_ref_set"] = s.mag_ref_set != 0;
    d["heading_pending"] = s.heading_pending != 0;
    d["last_error"] = vec_out(s.last_error, 3);
    d["last_flags"] = s.last_flags;
    for (const StateVector &f : kStateVectors) {
        d[f.name] = vec_out(reinterpret_cast<const real *>(reinterpret_cast<const char *>(&s) + f.offset), f.n);
    }
    return d;
}

int read_flag(nb::handle v, const char *name) {
    if (PyBool_Check(v.ptr())) {
        return v.ptr() == Py_True ? 1 : 0;
    }
    if (PyIndex_Check(v.ptr())) {
        const long x = read_long(v, name);
        if (x != 0 && x != 1) {
            raise_value_error(std::string(name) + " must be a bool (0 or 1), got " + std::to_string(x));
        }
        return static_cast<int>(x);
    }
    const int t = PyObject_IsTrue(v.ptr());
    if (t < 0) {
        PyErr_Clear();
        raise_value_error(std::string(name) + " must be a bool");
    }
    return t;
}

void state_update(CoahrsState &s, nb::handle obj) {
    if (!nb::isinstance<nb::dict>(obj)) {
        throw nb::type_error("state must be a dict as returned by get_state()");
    }
    for (auto item : nb::borrow<nb::dict>(obj)) {
        if (!nb::isinstance<nb::str>(item.first)) {
            raise_value_error("state keys must be strings");
        }
        const std::string key = nb::cast<std::string>(item.first);
        nb::handle v = item.second;
        if (key == "quat") {
            read_vec(v, "quat", s.quat, 4);
        } else if (key == "mag_ref") {
            read_vec(v, "mag_ref", s.mag_ref, 3);
        } else if (key == "initialised") {
            s.initialised = read_flag(v, "initialised");
        } else if (key == "mag_ref_set") {
            s.mag_ref_set = read_flag(v, "mag_ref_set");
        } else if (key == "heading_pending") {
            s.heading_pending = read_flag(v, "heading_pending");
        } else if (key == "last_error") {
            read_vec(v, "last_error", s.last_error, 3);
        } else if (key == "last_flags") {
            PyObject *idx = PyNumber_Index(v.ptr());
            unsigned long long f = 0;
            bool ok = idx != nullptr;
            if (ok) {
                f = PyLong_AsUnsignedLongLong(idx);
                ok = !(f == static_cast<unsigned long long>(-1) && PyErr_Occurred()) && f <= UINT32_MAX;
                Py_DECREF(idx);
            }
            if (!ok) {
                PyErr_Clear();
                raise_value_error("last_flags must be an integer in [0, 2**32 - 1], got " +
                                  nb::cast<std::string>(nb::repr(v)));
            }
            s.last_flags = static_cast<uint32_t>(f);
        } else {
            bool found = false;
            for (const StateVector &f : kStateVectors) {
                if (key == f.name) {
                    read_vec(v, f.name, reinterpret_cast<real *>(reinterpret_cast<char *>(&s) + f.offset), f.n);
                    found = true;
                    break;
                }
            }
            if (!found) {
                std::string known = "quat, mag_ref, initialised, mag_ref_set, heading_pending, last_error, last_flags";
                for (const StateVector &f : kStateVectors) {
                    known += ", ";
                    known += f.name;
                }
                raise_value_error("unknown state key '" + key + "' (known: " + known + ")");
            }
        }
    }
}

// ------------------------------------------------------------------------------------------------
// Observer
// ------------------------------------------------------------------------------------------------

struct PyObserver {
    CoahrsObserver obs;
    bool busy = false; // update_batch is running with the GIL released

    void check_idle() const {
        if (busy) {
            throw std::runtime_error("this Observer is being used by update_batch in another thread");
        }
    }

    uint32_t update(const real *gyr, const real *acc, const real *mag, double dt) {
        check_idle();
        return coahrs_observer_update(&obs, gyr, acc, mag, static_cast<real>(dt));
    }
};

nb::tuple update_batch(PyObserver &self, const RealArray &gyr, const RealArray &acc, std::optional<RealArray> mag,
                       std::optional<RealArray> dt, std::optional<double> dt_fixed) {
    self.check_idle();
    if (gyr.ndim() != 2 || gyr.shape(1) != 3) {
        raise_value_error("gyr must have shape (N, 3), got " + shape_str(gyr));
    }
    const size_t n = gyr.shape(0);
    const std::string want = "(" + std::to_string(n) + ", 3)";
    if (acc.ndim() != 2 || acc.shape(0) != n || acc.shape(1) != 3) {
        raise_value_error("acc must have shape " + want + " like gyr, got " + shape_str(acc));
    }
    if (mag && (mag->ndim() != 2 || mag->shape(0) != n || mag->shape(1) != 3)) {
        raise_value_error("mag must have shape " + want + " like gyr (or be None), got " + shape_str(*mag));
    }
    if (dt && (dt->ndim() != 1 || dt->shape(0) != n)) {
        raise_value_error("dt must have shape (" + std::to_string(n) + ",) like gyr (or be None), got " +
                          shape_str(*dt));
    }
    double fixed = 0.0;
    if (!dt) {
        if (!dt_fixed || !(std::isfinite(*dt_fixed) && *dt_fixed > 0.0)) {
            raise_value_error("dt_fixed must be a positive finite number (seconds) when dt is None");
        }
        fixed = *dt_fixed;
    } else if (dt_fixed) {
        fixed = *dt_fixed; // ignored by the core when dt is given
    }

    // The outputs are NumPy's own arrays (numpy.empty: plain ndarrays owning their data, with
    // NumPy's allocator and its huge-page hint for large ones). The bias is constant where the core
    // never changes it (paper mode): zero there, from numpy.zeros (pages nobody writes), and the
    // loop is asked for no bias.
    const real *sb = self.obs.state.bias.gyr;
    const bool zero_bias = self.obs.params.variant == COAHRS_VARIANT_PAPER && sb[0] == 0 && sb[1] == 0 && sb[2] == 0;
    void *q_ptr = nullptr, *f_ptr = nullptr, *b_ptr = nullptr;
    nb::object quat = new_array(n, 4, COAHRS_REAL_NAME, false, &q_ptr);
    nb::object flags = new_array(n, 0, "uint32", false, &f_ptr);
    nb::object bias = new_array(n, 3, COAHRS_REAL_NAME, zero_bias, &b_ptr);
    real *q_out = static_cast<real *>(q_ptr);
    uint32_t *f_out = static_cast<uint32_t *>(f_ptr);
    real *b_out = static_cast<real *>(b_ptr);

    const real *g = gyr.data();
    const real *a = acc.data();
    const real *m = mag ? mag->data() : nullptr;
    const real *d = dt ? dt->data() : nullptr;
    int rc;
    self.busy = true;
    {
        // The C loop touches only this Observer and the arrays above (kept alive by the caller's
        // references): other threads may run Python, or other Observers, meanwhile.
        nb::gil_scoped_release release;
        rc = coahrs_observer_update_batch_bias(&self.obs, g, a, m, d, static_cast<real>(fixed), n, q_out, f_out,
                                               zero_bias ? nullptr : b_out);
    }
    self.busy = false;
    if (rc != COAHRS_OK) {
        throw std::runtime_error("coahrs_observer_update_batch failed with status " + std::to_string(rc));
    }
    return nb::make_tuple(quat, flags, bias);
}

// The joint and chain classes (_core_joint.cpp).
void bind_joint(nb::module_ &m);

} // namespace COAHRS_BINDING_NS

using namespace COAHRS_BINDING_NS;

#ifdef COAHRS_USE_FLOAT
NB_MODULE(_core_f, m) {
    m.doc() = "Low-level binding of the coahrs C core built in single precision (COAHRS_USE_FLOAT): the same API "
              "as coahrs._core, with float32 batch arrays. See coahrs.estimate(..., dtype=numpy.float32).";
#else
NB_MODULE(_core, m) {
    m.doc() = "Low-level binding of the coahrs C core (double precision). See coahrs.Observer for the "
              "user-facing API.";
#endif
    m.attr("REAL_DTYPE") = COAHRS_REAL_NAME; // numpy dtype name of the core's coahrs_real
    m.attr("REAL_EPS") = static_cast<double>(COAHRS_EPS);

    // Flag bits and frames.
    m.attr("FLAG_INITIALISED") = static_cast<uint32_t>(COAHRS_FLAG_INITIALISED);
    m.attr("FLAG_NO_ACC") = static_cast<uint32_t>(COAHRS_FLAG_NO_ACC);
    m.attr("FLAG_NO_MAG") = static_cast<uint32_t>(COAHRS_FLAG_NO_MAG);
    m.attr("FLAG_BAD_GYR") = static_cast<uint32_t>(COAHRS_FLAG_BAD_GYR);
    m.attr("FLAG_BAD_DT") = static_cast<uint32_t>(COAHRS_FLAG_BAD_DT);
    m.attr("FLAG_SATURATED") = static_cast<uint32_t>(COAHRS_FLAG_SATURATED);
    m.attr("FLAG_UNINITIALISED") = static_cast<uint32_t>(COAHRS_FLAG_UNINITIALISED);
    m.attr("FLAG_REST") = static_cast<uint32_t>(COAHRS_FLAG_REST);
    m.attr("FLAG_ACC_DISTURBED") = static_cast<uint32_t>(COAHRS_FLAG_ACC_DISTURBED);
    m.attr("FLAG_MAG_DISTURBED") = static_cast<uint32_t>(COAHRS_FLAG_MAG_DISTURBED);
    m.attr("FLAG_MAG_NEW_FIELD") = static_cast<uint32_t>(COAHRS_FLAG_MAG_NEW_FIELD);
    m.attr("FLAG_GYR_SATURATED") = static_cast<uint32_t>(COAHRS_FLAG_GYR_SATURATED);
    m.attr("FLAG_GAP") = static_cast<uint32_t>(COAHRS_FLAG_GAP);
    m.attr("FLAG_HEADING_SET") = static_cast<uint32_t>(COAHRS_FLAG_HEADING_SET);
    m.attr("FLAG_BIAS_CONVERGED") = static_cast<uint32_t>(COAHRS_FLAG_BIAS_CONVERGED);
    m.attr("VARIANT_PAPER") = static_cast<int>(COAHRS_VARIANT_PAPER);
    m.attr("VARIANT_EXTENDED") = static_cast<int>(COAHRS_VARIANT_EXTENDED);
    m.attr("FRAME_NED") = static_cast<int>(COAHRS_FRAME_NED);
    m.attr("FRAME_ENU") = static_cast<int>(COAHRS_FRAME_ENU);
    m.attr("PARAM_NAMES") = nb::tuple(param_names());

    m.def(
        "default_params",
        [](const std::string &variant) {
            if (variant == "paper") {
                return params_to_dict(coahrs_params_default);
            }
            if (variant == "extended") {
                return params_to_dict(coahrs_params_extended_default);
            }
            raise_value_error("variant must be 'paper' or 'extended', got '" + variant + "'");
        },
        "variant"_a = "paper",
        "The default parameters (coahrs_params_default, or coahrs_params_extended_default) as a dict keyed by "
        "the CoahrsParams field names.");

    m.def(
        "check_params",
        [](nb::handle params) { return params_to_dict(params_from(params, coahrs_params_default)); },
        "params"_a.none(),
        "Fill CoahrsParams from the defaults overridden by ``params`` (unknown key: ValueError), run "
        "coahrs_params_check and raise ValueError('{name} must be in [{min}, {max}], got {value}') on "
        "failure. Returns the complete parameter dict.");

    nb::class_<PyObserver>(m, "Observer",
                           "The complementary observer (C CoahrsObserver). Not for concurrent use from several "
                           "threads.")
        .def(
            "__init__",
            [](PyObserver *self, nb::handle params) {
                const CoahrsParams p = params_from(params, coahrs_params_default);
                new (self) PyObserver();
                const int rc = coahrs_observer_init(&self->obs, &p);
                if (rc != COAHRS_OK) {
                    throw std::runtime_error("coahrs_observer_init failed with status " + std::to_string(rc));
                }
            },
            "params"_a.none() = nb::none(),
            "Create an observer from the default parameters overridden by the dict ``params``.")
        .def(
            "reset",
            [](PyObserver &self, nb::handle quat0) {
                self.check_idle();
                int rc;
                if (quat0.is_none()) {
                    rc = coahrs_observer_reset(&self.obs, nullptr);
                } else {
                    real q[4];
                    read_vec(quat0, "quat0", q, 4);
                    rc = coahrs_observer_reset(&self.obs, q);
                }
                if (rc == COAHRS_ERR_ARGUMENT) {
                    raise_value_error("quat0 must be a non-zero finite quaternion [w, x, y, z]");
                }
                if (rc != COAHRS_OK) {
                    throw std::runtime_error("coahrs_observer_reset failed with status " + std::to_string(rc));
                }
            },
            "quat0"_a.none() = nb::none(),
            "Reset the state; quat0 [w, x, y, z] (normalised), or None to initialise from the next usable "
            "accelerometer (and magnetometer) sample.")
        .def(
            "update",
            [](PyObserver &self, nb::handle gyr, nb::handle acc, nb::handle mag, double dt) {
                // read_vec copies C-contiguous float64 vectors straight from their buffer; other
                // array-likes (lists, float32, views) go through numpy.ascontiguousarray.
                real g[3], a[3], h[3];
                read_vec(gyr, "gyr", g, 3);
                read_vec(acc, "acc", a, 3);
                const bool has_mag = !mag.is_none();
                if (has_mag) {
                    read_vec(mag, "mag", h, 3);
                }
                return self.update(g, a, has_mag ? h : nullptr, dt);
            },
            "gyr"_a, "acc"_a, "mag"_a.none(), "dt"_a,
            nb::sig("def update(self, gyr: numpy.typing.ArrayLike, acc: numpy.typing.ArrayLike, "
                    "mag: numpy.typing.ArrayLike | None, dt: float) -> int"),
            "Process one sample: gyr (rad/s), acc (any unit), mag (any unit) or None, dt (s); 3-vectors. "
            "Returns the FLAG_* bits of this sample.")
        .def(
            "step",
            [](PyObserver &self, nb::handle gyr, nb::handle acc, nb::handle mag, double dt) {
                // update() and quat in one call: the streaming path of coahrs.Observer.update.
                real g[3], a[3], h[3], q[4];
                read_vec(gyr, "gyr", g, 3);
                read_vec(acc, "acc", a, 3);
                const bool has_mag = !mag.is_none();
                if (has_mag) {
                    read_vec(mag, "mag", h, 3);
                }
                const uint32_t flags = self.update(g, a, has_mag ? h : nullptr, dt);
                coahrs_observer_get_quat(&self.obs, q);
                return nb::make_tuple(flags, vec_out(q, 4));
            },
            "gyr"_a, "acc"_a, "mag"_a.none(), "dt"_a,
            nb::sig("def step(self, gyr: numpy.typing.ArrayLike, acc: numpy.typing.ArrayLike, "
                    "mag: numpy.typing.ArrayLike | None, dt: float) -> tuple[int, numpy.typing.NDArray[numpy.float64]]"),
            "update() and then quat in one call: returns (flags, quat [w, x, y, z] float64, a new array).")
        .def("update_batch", &update_batch, "gyr"_a, "acc"_a, "mag"_a.none() = nb::none(),
             "dt"_a.none() = nb::none(), "dt_fixed"_a.none() = nb::none(),
             "Process N samples: gyr, acc (N, 3), mag (N, 3) or None, dt (N,) or None to use dt_fixed. "
             "Returns (quat (N, 4), flags (N,) uint32, gyr_bias (N, 3) rad/s), quat and gyr_bias of the core's "
             "type (REAL_DTYPE: " COAHRS_REAL_NAME "). Releases the GIL during the loop.")
        .def_prop_ro(
            "quat",
            [](PyObserver &self) {
                self.check_idle();
                real q[4];
                coahrs_observer_get_quat(&self.obs, q);
                return vec_out(q, 4);
            },
            "Current attitude [w, x, y, z] (sensor to earth), a new array.")
        .def(
            "get_state",
            [](PyObserver &self) {
                self.check_idle();
                CoahrsState s;
                coahrs_observer_get_state(&self.obs, &s);
                return state_to_dict(s);
            },
            "The state as a dict (quat, mag_ref, initialised, mag_ref_set, heading_pending, last_error, last_flags, ...).")
        .def(
            "set_state",
            [](PyObserver &self, nb::handle state) {
                self.check_idle();
                CoahrsState s;
                coahrs_observer_get_state(&self.obs, &s);
                state_update(s, state); // keys not given keep their current values
                coahrs_observer_set_state(&self.obs, &s);
            },
            "state"_a,
            "Restore a state saved by get_state() (values copied exactly); later updates continue as if "
            "never interrupted. Keys left out keep their current values.")
        .def(
            "set_params",
            [](PyObserver &self, nb::handle params) {
                self.check_idle();
                const CoahrsParams p = params_from(params, self.obs.params);
                const int rc = coahrs_observer_set_params(&self.obs, &p);
                if (rc != COAHRS_OK) {
                    throw std::runtime_error("coahrs_observer_set_params failed with status " + std::to_string(rc));
                }
            },
            "params"_a,
            "Change the parameters named in the dict (the others keep their current values); the state "
            "is kept.")
        .def_prop_ro(
            "params",
            [](PyObserver &self) {
                self.check_idle();
                return params_to_dict(self.obs.params);
            },
            "The current parameters as a dict.")
        .def(
            "diagnostics",
            [](PyObserver &self) {
                self.check_idle();
                const CoahrsDiagnostics d = coahrs_observer_diagnostics(&self.obs);
                nb::dict r;
                r["error_angle"] = static_cast<double>(d.error_angle);
                r["error"] = vec_out(d.error, 3);
                r["flags"] = d.flags;
                return r;
            },
            "Diagnostics of the last sample: error_angle (rad), error (q_e vector part), flags.");

    m.def(
        "lma_step",
        [](nb::handle q, nb::handle acc, nb::handle mag, nb::handle acc_ref, nb::handle mag_ref, double lambda_,
           double alpha, double mag_weight) {
            real qv[4], a[3], h[3], ar[3], mr[3] = {0, 0, 0}, out[4];
            read_vec(q, "q", qv, 4);
            read_vec(acc, "acc", a, 3);
            read_vec(acc_ref, "acc_ref", ar, 3);
            const bool has_mag = !mag.is_none();
            if (has_mag) {
                read_vec(mag, "mag", h, 3);
            }
            if (!mag_ref.is_none()) {
                read_vec(mag_ref, "mag_ref", mr, 3);
            } else if (has_mag) {
                raise_value_error("mag_ref is required when mag is given");
            }
            CoahrsLmaSettings st;
            st.lambda = static_cast<real>(lambda_);
            st.alpha = static_cast<real>(alpha);
            st.mag_weight = static_cast<real>(mag_weight);
            coahrs_lma_step(qv, a, has_mag ? h : nullptr, ar, mr, &st, out);
            return vec_out(out, 4);
        },
        "q"_a, "acc"_a, "mag"_a.none(), "acc_ref"_a, "mag_ref"_a.none(), "lambda_"_a, "alpha"_a, "mag_weight"_a,
        "One Levenberg-Marquardt step (coahrs_lma_step) linearised at q; returns q_m.");

    m.def(
        "attitude_from_vectors",
        [](nb::handle acc, nb::handle mag, nb::handle acc_ref, nb::handle mag_ref) {
            real a[3], h[3], ar[3], mr[3] = {0, 0, 0}, q[4];
            read_vec(acc, "acc", a, 3);
            read_vec(acc_ref, "acc_ref", ar, 3);
            const bool has_mag = !mag.is_none();
            if (has_mag) {
                read_vec(mag, "mag", h, 3);
            }
            if (!mag_ref.is_none()) {
                read_vec(mag_ref, "mag_ref", mr, 3);
            } else if (has_mag) {
                raise_value_error("mag_ref is required when mag is given");
            }
            const int rc = coahrs_attitude_from_vectors(a, has_mag ? h : nullptr, ar, mr, q);
            if (rc != COAHRS_OK) {
                raise_value_error("attitude_from_vectors: acc is zero or not finite, or mag is zero, not finite "
                                  "or parallel to acc (status " +
                                  std::to_string(rc) + ")");
            }
            return vec_out(q, 4);
        },
        "acc"_a, "mag"_a.none(), "acc_ref"_a, "mag_ref"_a.none() = nb::none(),
        "Closed-form attitude from one accelerometer (and magnetometer) sample "
        "(coahrs_attitude_from_vectors).");

    m.def(
        "crossover_rad_s",
        [](double k_sat, double k_lin, double boundary_layer) {
            return static_cast<double>(coahrs_crossover_rad_s(static_cast<real>(k_sat), static_cast<real>(k_lin),
                                                              static_cast<real>(boundary_layer)));
        },
        "k_sat"_a, "k_lin"_a, "boundary_layer"_a,
        "Crossover angular frequency K = k_sat/rho + k_lin of the linearised observer (rad/s).");

    m.def(
        "quat_mul",
        [](nb::handle a, nb::handle b) {
            real qa[4], qb[4], r[4];
            read_vec(a, "a", qa, 4);
            read_vec(b, "b", qb, 4);
            coahrs_quat_mul(qa, qb, r);
            return vec_out(r, 4);
        },
        "a"_a, "b"_a, "Hamilton product a (x) b of two quaternions [w, x, y, z].");
    m.def(
        "quat_rotate",
        [](nb::handle q, nb::handle v) {
            real qv[4], vv[3], r[3];
            read_vec(q, "q", qv, 4);
            read_vec(v, "v", vv, 3);
            coahrs_quat_rotate(qv, vv, r);
            return vec_out(r, 3);
        },
        "q"_a, "v"_a, "R(q) v = q (x) [0, v] (x) q* for a unit quaternion q.");
    m.def(
        "quat_from_rotvec",
        [](nb::handle rv) {
            real r[3], q[4];
            read_vec(rv, "rv", r, 3);
            coahrs_quat_from_rotvec(r, q);
            return vec_out(q, 4);
        },
        "rv"_a, "exp(rv / 2): the unit quaternion of a rotation vector (rad).");
    m.def(
        "quat_from_matrix",
        [](nb::handle mat) {
            real mm[9], q[4];
            read_vec(mat, "m", mm, 9, true);
            coahrs_quat_from_matrix(mm, q);
            return vec_out(q, 4);
        },
        "m"_a, "Unit quaternion (w >= 0) of a rotation matrix, 3x3 or 9 values row-major.");

    bind_joint(m);
}
