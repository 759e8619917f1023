/*
 * vgrasp._accel: the compiled fast path of the per-frame Python work.
 *
 * Two functions, each the exact counterpart of a pure-Python reference that stays the tested
 * definition (tests/test_accel.py compares them on every frame of every shipped recording and on
 * hypothesis-generated malformed frames):
 *
 *   frame_v6(obj)   vgrasp.leap.protocol.parse_v6_frame + HandFrame.from_leap/_validate, for the
 *                   *clean* case only. It never rejects anything: whatever is not plainly valid
 *                   (a wrong type, a missing key, a non-finite or borderline value, a duplicate
 *                   hand, a missing finger ...) returns None and the caller takes the Python path,
 *                   which raises the documented FrameError. So the fast path can only accept a
 *                   strict subset of what the reference accepts, with the same values.
 *   retarget(...)   vgrasp.hand.model.HandModel._retarget (analytic joint angles of one hand).
 *
 * Constants (axes, units, tolerances) are not written here: configure() receives them from the
 * Python modules that define them, once, at import.
 *
 * Built with -ffp-contract=off so that no multiply-add is fused: the arithmetic is the
 * reference's operation for operation.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* ---- constants from Python (configure) ---------------------------------------------------- */
static int L2W_AXES[3];        /* LEAP2WORLD_AXES: world axis i = L2W_SIGN[i] * leap axis L2W_AXES[i] */
static double L2W_SIGN[3];     /* LEAP2WORLD_SIGN */
static double MM_ = 0, US_ = 0; /* units */
static double UNIT_TOL = 0, ZERO_VEC = 0, PARALLEL_MAX = 0, INT_LIMIT = 0, BORDER = 0;
static double HINGE_MIN_SIN = 0, DIRECT_MIN_COS = 0, HINGE_EPS = 0;
static int configured = 0;

/* interned keys */
static PyObject *k_timestamp, *k_id, *k_hands, *k_pointables, *k_tool, *k_handId, *k_type,
    *k_palmPosition, *k_palmNormal, *k_direction, *k_palmVelocity, *k_confidence, *k_grabStrength,
    *k_pinchStrength, *k_mcp, *k_pip, *k_dip, *k_btip, *k_tip, *k_carp, *k_bases, *k_extended,
    *s_right, *s_left;

/* layout of a hand's data block (doubles) -- mirrored by vgrasp/leap/frame.py FAST_LAYOUT */
enum {
    O_POS = 0, O_NORMAL = 3, O_DIR = 6, O_VEL = 9, O_JOINTS = 12, O_P2W = 72, O_QUAT = 81,
    O_CARP = 85, O_BASES = 100, N_DATA = 280
};

#define MAX_POINTABLES 64

/* ---- readers: 1 = in the fast subset (value stored), 0 = not (take the Python path) --------- */

static int num(PyObject *o, double *out)
{
    double v;
    if (o == NULL)
        return 0;
    if (PyFloat_CheckExact(o)) {
        v = PyFloat_AS_DOUBLE(o);
    } else if (PyLong_CheckExact(o)) { /* bool is a subclass, so not exact */
        v = PyLong_AsDouble(o);
        if (v == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            return 0;
        }
    } else {
        return 0;
    }
    if (!isfinite(v) || fabs(v) > INT_LIMIT)
        return 0;
    *out = v;
    return 1;
}

static int vec3(PyObject *o, double *out)
{
    if (o == NULL || !PyList_CheckExact(o) || PyList_GET_SIZE(o) != 3)
        return 0;
    for (Py_ssize_t i = 0; i < 3; i++)
        if (!num(PyList_GET_ITEM(o, i), out + i))
            return 0;
    return 1;
}

/* an exact int that fits a long long */
static int integer(PyObject *o, long long *out)
{
    if (o == NULL || !PyLong_CheckExact(o))
        return 0;
    int overflow = 0;
    long long v = PyLong_AsLongLongAndOverflow(o, &overflow);
    if (overflow || (v == -1 && PyErr_Occurred())) {
        PyErr_Clear();
        return 0;
    }
    *out = v;
    return 1;
}

static PyObject *get(PyObject *d, PyObject *key) /* borrowed or NULL; never sets an error */
{
    PyObject *v = PyDict_GetItemWithError(d, key);
    if (v == NULL && PyErr_Occurred())
        PyErr_Clear();
    return v;
}

/* leap -> world axes (the signed permutation of vgrasp.units), optionally scaled */
static void to_world(const double *leap, double *world, double scale)
{
    double v[3];
    for (int i = 0; i < 3; i++)
        v[i] = leap[L2W_AXES[i]] * L2W_SIGN[i];
    for (int i = 0; i < 3; i++)
        world[i] = scale == 1.0 ? v[i] : v[i] * scale;
}

/* HandFrame's _unit: length within tolerance of 1 (and not near a threshold), then normalised */
static int unit(double *v)
{
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (n < ZERO_VEC + BORDER || fabs(n - 1.0) > UNIT_TOL - BORDER)
        return 0;
    v[0] = v[0] / n;
    v[1] = v[1] / n;
    v[2] = v[2] / n;
    return 1;
}

/* vgrasp.units.palm_basis, operation for operation; row-major 3x3 into m */
static int palm_basis(const double *normal, const double *direction, double *m)
{
    double n = sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
    if (n < 1e-12)
        return 0;
    double y0 = normal[0] / n, y1 = normal[1] / n, y2 = normal[2] / n;
    double d0 = direction[0], d1 = direction[1], d2 = direction[2];
    double k = d0 * y0 + d1 * y1 + d2 * y2;
    double z0 = d0 - k * y0, z1 = d1 - k * y1, z2 = d2 - k * y2;
    n = sqrt(z0 * z0 + z1 * z1 + z2 * z2);
    if (n < 1e-12)
        return 0;
    z0 = z0 / n;
    z1 = z1 / n;
    z2 = z2 / n;
    double x0 = y1 * z2 - y2 * z1, x1 = y2 * z0 - y0 * z2, x2 = y0 * z1 - y1 * z0;
    double r[9] = {x0, y0, z0, x1, y1, z1, x2, y2, z2};
    memcpy(m, r, sizeof r);
    return 1;
}

/* vgrasp.units.mat_to_quat (x, y, z, w), w >= 0 */
static void mat_to_quat(const double *m, double *q)
{
#define M(i, j) m[3 * (i) + (j)]
    double t = M(0, 0) + M(1, 1) + M(2, 2), s, w, x, y, z;
    if (t > 0) {
        s = sqrt(t + 1.0) * 2;
        w = 0.25 * s; x = (M(2, 1) - M(1, 2)) / s; y = (M(0, 2) - M(2, 0)) / s; z = (M(1, 0) - M(0, 1)) / s;
    } else if (M(0, 0) > M(1, 1) && M(0, 0) > M(2, 2)) {
        s = sqrt(1.0 + M(0, 0) - M(1, 1) - M(2, 2)) * 2;
        w = (M(2, 1) - M(1, 2)) / s; x = 0.25 * s; y = (M(0, 1) + M(1, 0)) / s; z = (M(0, 2) + M(2, 0)) / s;
    } else if (M(1, 1) > M(2, 2)) {
        s = sqrt(1.0 + M(1, 1) - M(0, 0) - M(2, 2)) * 2;
        w = (M(0, 2) - M(2, 0)) / s; x = (M(0, 1) + M(1, 0)) / s; y = 0.25 * s; z = (M(1, 2) + M(2, 1)) / s;
    } else {
        s = sqrt(1.0 + M(2, 2) - M(0, 0) - M(1, 1)) * 2;
        w = (M(1, 0) - M(0, 1)) / s; x = (M(0, 2) + M(2, 0)) / s; y = (M(1, 2) + M(2, 1)) / s; z = 0.25 * s;
    }
#undef M
    double n = sqrt(x * x + y * y + z * z + w * w);
    x /= n; y /= n; z /= n; w /= n;
    if (w < 0) {
        x = -x; y = -y; z = -z; w = -w;
    }
    q[0] = x; q[1] = y; q[2] = z; q[3] = w;
}

/* an optional strength: absent/None -> Py_None; else clamped to [0, 1]; 0 = not in the subset */
static int strength(PyObject *o, PyObject **out)
{
    double v;
    if (o == NULL || o == Py_None) {
        Py_INCREF(Py_None);
        *out = Py_None;
        return 1;
    }
    if (!num(o, &v))
        return 0;
    v = v > 0.0 ? v : 0.0; /* Python's min(1.0, max(0.0, v)), signed zeros included */
    v = v < 1.0 ? v : 1.0;
    *out = PyFloat_FromDouble(v);
    return *out != NULL;
}

/* ---- one hand -------------------------------------------------------------------------------- */

/* the hand as (side, hand_id, data, grab, pinch, extended, confidence, has_carp, has_bases),
 * or NULL without an error when it is not in the fast subset (NULL with an error: out of memory) */
static PyObject *hand_fast(PyObject *hand, PyObject **ptr, long long *ptr_hand, Py_ssize_t n_ptr)
{
    double data[N_DATA];
    double leap[3];
    long long hid;
    PyObject *by_type[5] = {NULL, NULL, NULL, NULL, NULL};

    if (!PyDict_CheckExact(hand))
        return NULL;
    PyObject *id_obj = get(hand, k_id);
    if (!integer(id_obj, &hid))
        return NULL;
    PyObject *type = get(hand, k_type);
    PyObject *side;
    if (type == NULL || !PyUnicode_CheckExact(type))
        return NULL;
    if (PyUnicode_Compare(type, s_right) == 0)
        side = s_right;
    else if (PyUnicode_Compare(type, s_left) == 0)
        side = s_left;
    else
        return NULL;
    if (PyErr_Occurred())
        return NULL;

    for (Py_ssize_t i = 0; i < n_ptr; i++) {
        if (ptr_hand[i] != hid)
            continue;
        PyObject *p = ptr[i];
        PyObject *t_obj = get(p, k_type);
        long long t;
        if (t_obj != NULL) {
            if (!integer(t_obj, &t))
                return NULL;
        } else {
            if (!integer(get(p, k_id), &t) || t < 0)
                return NULL;
            t = t % 10;
        }
        if (t < 0 || t > 4 || by_type[t] != NULL)
            return NULL;
        by_type[t] = p;
    }
    for (int t = 0; t < 5; t++)
        if (by_type[t] == NULL)
            return NULL;

    /* palm */
    if (!vec3(get(hand, k_palmPosition), leap))
        return NULL;
    to_world(leap, data + O_POS, MM_);
    if (!vec3(get(hand, k_palmNormal), leap))
        return NULL;
    to_world(leap, data + O_NORMAL, 1.0);
    if (!vec3(get(hand, k_direction), leap))
        return NULL;
    to_world(leap, data + O_DIR, 1.0);
    PyObject *vel = get(hand, k_palmVelocity);
    if (vel == NULL || vel == Py_None) {
        leap[0] = leap[1] = leap[2] = 0.0;
    } else if (!vec3(vel, leap)) {
        return NULL;
    }
    to_world(leap, data + O_VEL, MM_);

    /* fingers */
    PyObject *const joint_keys[3] = {k_mcp, k_pip, k_dip};
    int has_carp = 1, has_bases = 1, has_ext = 1;
    int ext[5];
    for (int t = 0; t < 5; t++) {
        PyObject *p = by_type[t];
        for (int j = 0; j < 4; j++) {
            PyObject *v;
            if (j < 3) {
                v = get(p, joint_keys[j]);
            } else {
                v = get(p, k_btip);
                if (v == NULL)
                    v = get(p, k_tip);
            }
            if (!vec3(v, leap))
                return NULL;
            to_world(leap, data + O_JOINTS + 12 * t + 3 * j, MM_);
        }
        PyObject *c = get(p, k_carp);
        if (c == NULL || c == Py_None) {
            has_carp = 0;
        } else {
            if (!vec3(c, leap))
                return NULL;
            to_world(leap, data + O_CARP + 3 * t, MM_);
        }
        PyObject *b = get(p, k_bases);
        if (b == NULL || b == Py_None) {
            has_bases = 0;
        } else {
            if (!PyList_CheckExact(b) || PyList_GET_SIZE(b) != 4)
                return NULL;
            for (int bone = 0; bone < 4; bone++) {
                PyObject *rows = PyList_GET_ITEM(b, bone);
                if (!PyList_CheckExact(rows) || PyList_GET_SIZE(rows) != 3)
                    return NULL;
                for (int r = 0; r < 3; r++) {
                    if (!vec3(PyList_GET_ITEM(rows, r), leap))
                        return NULL;
                    to_world(leap, data + O_BASES + 36 * t + 9 * bone + 3 * r, 1.0);
                }
            }
        }
        PyObject *e = get(p, k_extended);
        if (e == NULL || e == Py_None) {
            has_ext = 0;
        } else if (e == Py_True || e == Py_False) {
            ext[t] = e == Py_True;
        } else {
            return NULL;
        }
    }

    /* HandFrame._validate: unit vectors, not parallel; the palm basis and its quaternion */
    if (!unit(data + O_NORMAL) || !unit(data + O_DIR))
        return NULL;
    const double *nv = data + O_NORMAL, *dv = data + O_DIR;
    double dot = nv[0] * dv[0] + nv[1] * dv[1] + nv[2] * dv[2];
    if (fabs(dot) > PARALLEL_MAX - BORDER)
        return NULL;
    if (!palm_basis(nv, dv, data + O_P2W))
        return NULL;
    mat_to_quat(data + O_P2W, data + O_QUAT);

    PyObject *grab = NULL, *pinch = NULL, *conf = NULL, *exts = NULL, *bytes = NULL;
    if (!strength(get(hand, k_grabStrength), &grab) || !strength(get(hand, k_pinchStrength), &pinch))
        goto fail;
    PyObject *c_obj = get(hand, k_confidence);
    if (c_obj == NULL || c_obj == Py_None) {
        conf = PyFloat_FromDouble(1.0);
    } else if (!strength(c_obj, &conf)) {
        goto fail;
    }
    if (conf == NULL)
        goto fail;
    if (has_ext) {
        exts = PyTuple_New(5);
        if (exts == NULL)
            goto fail;
        for (int t = 0; t < 5; t++) {
            PyObject *bv = ext[t] ? Py_True : Py_False;
            Py_INCREF(bv);
            PyTuple_SET_ITEM(exts, t, bv);
        }
    } else {
        Py_INCREF(Py_None);
        exts = Py_None;
    }
    bytes = PyBytes_FromStringAndSize((const char *)data, sizeof data);
    if (bytes == NULL)
        goto fail;
    return Py_BuildValue("(OONNNNNOO)", side, id_obj, bytes, grab, pinch, exts, conf,
                         has_carp ? Py_True : Py_False, has_bases ? Py_True : Py_False);
fail:
    Py_XDECREF(grab);
    Py_XDECREF(pinch);
    Py_XDECREF(conf);
    Py_XDECREF(exts);
    Py_XDECREF(bytes);
    return NULL;
}

/* ---- one frame ------------------------------------------------------------------------------- */

PyDoc_STRVAR(frame_v6_doc,
"frame_v6(obj) -> (timestamp_s, frame_id, hands) or None\n\n"
"The clean-case fast path of vgrasp.leap.protocol.parse_v6_frame: a protocol-v6 frame object whose\n"
"every hand is valid. Each hand is (side, hand_id, data: bytes of float64, grab, pinch, extended,\n"
"confidence, has_carp, has_bases); data's layout is vgrasp.leap.frame.FAST_LAYOUT. Returns None\n"
"whenever anything is not plainly valid, so that the Python parser reports it.");

static PyObject *frame_v6(PyObject *self, PyObject *obj)
{
    double ts;
    PyObject *ptr[MAX_POINTABLES];
    long long ptr_hand[MAX_POINTABLES];
    Py_ssize_t n_ptr = 0;

    if (!configured) {
        PyErr_SetString(PyExc_RuntimeError, "vgrasp._accel.configure() was not called");
        return NULL;
    }
    if (!PyDict_CheckExact(obj))
        Py_RETURN_NONE;
    if (!num(get(obj, k_timestamp), &ts))
        Py_RETURN_NONE;
    PyObject *fid = get(obj, k_id);
    long long fid_v;
    if (fid == NULL || fid == Py_None)
        fid = NULL; /* -> 0 */
    else if (!integer(fid, &fid_v))
        Py_RETURN_NONE;
    PyObject *hands = get(obj, k_hands);
    if (hands == NULL || !PyList_CheckExact(hands))
        Py_RETURN_NONE;
    PyObject *pointables = get(obj, k_pointables);
    if (pointables != NULL && pointables != Py_None) {
        if (!PyList_CheckExact(pointables) || PyList_GET_SIZE(pointables) > MAX_POINTABLES)
            Py_RETURN_NONE;
        for (Py_ssize_t i = 0; i < PyList_GET_SIZE(pointables); i++) {
            PyObject *p = PyList_GET_ITEM(pointables, i);
            if (!PyDict_CheckExact(p))
                Py_RETURN_NONE;
            if (get(p, k_tool) == Py_True)
                continue;
            if (!integer(get(p, k_handId), &ptr_hand[n_ptr]))
                Py_RETURN_NONE;
            ptr[n_ptr++] = p;
        }
    }
    Py_ssize_t n_hands = PyList_GET_SIZE(hands);
    if (n_hands > 2)
        Py_RETURN_NONE; /* at most one per side can be kept: the reference reports the rest */
    PyObject *out = PyTuple_New(n_hands);
    if (out == NULL)
        return NULL;
    long long ids[2];
    PyObject *sides[2];
    for (Py_ssize_t h = 0; h < n_hands; h++) {
        PyObject *hf = hand_fast(PyList_GET_ITEM(hands, h), ptr, ptr_hand, n_ptr);
        if (hf == NULL) {
            Py_DECREF(out);
            if (PyErr_Occurred())
                return NULL;
            Py_RETURN_NONE;
        }
        PyTuple_SET_ITEM(out, h, hf);
        integer(PyTuple_GET_ITEM(hf, 1), &ids[h]);
        sides[h] = PyTuple_GET_ITEM(hf, 0);
    }
    if (n_hands == 2 && (ids[0] == ids[1] || sides[0] == sides[1])) {
        Py_DECREF(out);
        Py_RETURN_NONE;
    }
    PyObject *frame_id = fid == NULL ? PyLong_FromLong(0) : (Py_INCREF(fid), fid);
    if (frame_id == NULL) {
        Py_DECREF(out);
        return NULL;
    }
    return Py_BuildValue("(dNN)", ts * US_, frame_id, out);
}

/* ---- retargeting ----------------------------------------------------------------------------- */

static int read_doubles(PyObject *o, Py_buffer *view, Py_ssize_t n, int writable, const char *what)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, view, flags) < 0)
        return 0;
    if (view->itemsize != 8 || view->format == NULL || strcmp(view->format, "d") != 0 ||
        view->len != n * 8) {
        PyErr_Format(PyExc_ValueError, "%s must be %zd contiguous float64 values", what, n);
        PyBuffer_Release(view);
        return 0;
    }
    return 1;
}

/* Python's float % for a positive divisor (the result takes the divisor's sign) */
static double py_mod(double a, double b)
{
    double m = fmod(a, b);
    if (m) {
        if ((b < 0) != (m < 0))
            m += b;
    } else {
        m = copysign(0.0, b);
    }
    return m;
}

static double wrap(double a) /* _wrap: to (-pi, pi] */
{
    return Py_MATH_PI - py_mod(Py_MATH_PI - a, 2 * Py_MATH_PI);
}

PyDoc_STRVAR(retarget_doc,
"retarget(joints, frame2world, root_t, bases, out) -> None\n\n"
"HandModel._retarget in C. joints (5, 4, 3) m; frame2world (3, 3); root_t (5, 3, 3) the fingers'\n"
"root rotations transposed; bases (5, 4, 3, 3) in the palm frame, or None; out (5, 4)\n"
"float64, written with abd, flex1, flex2, flex3 per finger (rad). All C-contiguous float64.");

static PyObject *retarget(PyObject *self, PyObject *args)
{
    PyObject *jo, *po, *ro, *bo, *oo;
    Py_buffer jv, pv, rv, bv, ov;
    if (!PyArg_ParseTuple(args, "OOOOO:retarget", &jo, &po, &ro, &bo, &oo))
        return NULL;
    if (!configured) {
        PyErr_SetString(PyExc_RuntimeError, "vgrasp._accel.configure() was not called");
        return NULL;
    }
    if (!read_doubles(jo, &jv, 60, 0, "joints"))
        return NULL;
    if (!read_doubles(po, &pv, 9, 0, "frame2world")) {
        PyBuffer_Release(&jv);
        return NULL;
    }
    if (!read_doubles(ro, &rv, 45, 0, "root_t")) {
        PyBuffer_Release(&jv); PyBuffer_Release(&pv);
        return NULL;
    }
    int has_b = bo != Py_None;
    if (has_b && !read_doubles(bo, &bv, 180, 0, "bases")) {
        PyBuffer_Release(&jv); PyBuffer_Release(&pv); PyBuffer_Release(&rv);
        return NULL;
    }
    if (!read_doubles(oo, &ov, 20, 1, "out")) {
        PyBuffer_Release(&jv); PyBuffer_Release(&pv); PyBuffer_Release(&rv);
        if (has_b) PyBuffer_Release(&bv);
        return NULL;
    }
    const double *J = jv.buf, *P = pv.buf, *RT = rv.buf, *B = has_b ? bv.buf : NULL;
    double *out = ov.buf;

    for (int f = 0; f < 5; f++) {
        /* m = rt[f] @ P.T  (rows a, b, c) */
        double m[9];
        const double *rt = RT + 9 * f;
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                m[3 * i + j] = rt[3 * i] * P[3 * j] + rt[3 * i + 1] * P[3 * j + 1] + rt[3 * i + 2] * P[3 * j + 2];
        const double *pts = J + 12 * f;
        double u[3][3];
        for (int k = 0; k < 3; k++) {
            const double *p = pts + 3 * k, *q = pts + 3 * k + 3;
            double d0 = q[0] - p[0], d1 = q[1] - p[1], d2 = q[2] - p[2];
            u[k][0] = m[0] * d0 + m[1] * d1 + m[2] * d2;
            u[k][1] = m[3] * d0 + m[4] * d1 + m[5] * d2;
            u[k][2] = m[6] * d0 + m[7] * d1 + m[8] * d2;
        }
        double x1 = u[0][0], y1 = u[0][1], z1 = u[0][2];
        double x2 = u[1][0], y2 = u[1][1], z2 = u[1][2];
        double x3 = u[2][0], y3 = u[2][1], z3 = u[2][2];
        double n1 = x1 * x1 + y1 * y1 + z1 * z1;
        double n2 = x2 * x2 + y2 * y2 + z2 * z2;
        double n3 = x3 * x3 + y3 * y3 + z3 * z3;
        double hx12 = y1 * z2 - z1 * y2, hy12 = z1 * x2 - x1 * z2, hz12 = x1 * y2 - y1 * x2;
        double hx23 = y2 * z3 - z2 * y3, hy23 = z2 * x3 - x2 * z3, hz23 = x2 * y3 - y2 * x3;
        double s12 = (hx12 * hx12 + hy12 * hy12 + hz12 * hz12) / (n1 * n2);
        double s23 = (hx23 * hx23 + hy23 * hy23 + hz23 * hz23) / (n2 * n3);
        double hx, hz, hs;
        if (s23 > s12) {
            hx = hx23; hz = hz23; hs = sqrt(s23);
        } else {
            hx = hx12; hz = hz12; hs = sqrt(s12);
        }
        double a_hinge = hx < 0 ? atan2(hz, -hx) : atan2(-hz, hx);
        double a_direct, cos_f1;
        if (B != NULL && hs < HINGE_MIN_SIN) {
            /* bx = rt[f] @ bases[f, 1, 0, :] (the proximal bone's x axis) */
            const double *bx_in = B + 36 * f + 9;
            double bx0 = rt[0] * bx_in[0] + rt[1] * bx_in[1] + rt[2] * bx_in[2];
            double bx2 = rt[6] * bx_in[0] + rt[7] * bx_in[1] + rt[8] * bx_in[2];
            a_direct = bx0 < 0 ? atan2(bx2, -bx0) : atan2(-bx2, bx0);
            cos_f1 = 1.0;
        } else {
            a_direct = atan2(x1, z1);
            cos_f1 = sqrt((x1 * x1 + z1 * z1) / n1);
        }
        int use_direct = (hs < HINGE_MIN_SIN && cos_f1 >= DIRECT_MIN_COS) || hs < HINGE_EPS;
        double a = use_direct ? a_direct : a_hinge;
        double sa = sin(a), ca = cos(a);
        double p1 = atan2(-y1, x1 * sa + z1 * ca);
        double p2 = atan2(-y2, x2 * sa + z2 * ca);
        double p3 = atan2(-y3, x3 * sa + z3 * ca);
        out[4 * f] = a;
        out[4 * f + 1] = p1;
        out[4 * f + 2] = wrap(p2 - p1);
        out[4 * f + 3] = wrap(p3 - p2);
    }
    PyBuffer_Release(&jv); PyBuffer_Release(&pv); PyBuffer_Release(&rv);
    if (has_b) PyBuffer_Release(&bv);
    PyBuffer_Release(&ov);
    Py_RETURN_NONE;
}

/* ---- configuration --------------------------------------------------------------------------- */

PyDoc_STRVAR(configure_doc,
"configure(leap2world_axes, leap2world_sign, mm, us, unit_tolerance, zero_vector, parallel_max,\n"
"          int_limit, border, hinge_min_sin, direct_min_cos, hinge_eps) -> None\n\n"
"The constants, from the Python modules that define them (vgrasp.units, vgrasp.leap.frame,\n"
"vgrasp.leap.protocol, vgrasp.hand.model). leap2world: the signed permutation (3 ints, 3 floats).");

static PyObject *configure(PyObject *self, PyObject *args)
{
    int ax[3];
    double sg[3];
    if (!PyArg_ParseTuple(args, "(iii)(ddd)dddddddddd:configure", &ax[0], &ax[1], &ax[2], &sg[0], &sg[1], &sg[2],
                          &MM_, &US_, &UNIT_TOL, &ZERO_VEC, &PARALLEL_MAX, &INT_LIMIT, &BORDER, &HINGE_MIN_SIN,
                          &DIRECT_MIN_COS, &HINGE_EPS))
        return NULL;
    for (int i = 0; i < 3; i++) {
        if (ax[i] < 0 || ax[i] > 2) {
            PyErr_Format(PyExc_ValueError, "leap2world axes must be 0, 1 or 2, got %d", ax[i]);
            return NULL;
        }
        L2W_AXES[i] = ax[i];
        L2W_SIGN[i] = sg[i];
    }
    configured = 1;
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"frame_v6", frame_v6, METH_O, frame_v6_doc},
    {"retarget", retarget, METH_VARARGS, retarget_doc},
    {"configure", configure, METH_VARARGS, configure_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "vgrasp._accel",
    "The compiled fast path of vgrasp's per-frame work (see vgrasp/accel.py).", -1, methods,
};

PyMODINIT_FUNC PyInit__accel(void)
{
#define KEY(var, s) if ((var = PyUnicode_InternFromString(s)) == NULL) return NULL
    KEY(k_timestamp, "timestamp"); KEY(k_id, "id"); KEY(k_hands, "hands"); KEY(k_pointables, "pointables");
    KEY(k_tool, "tool"); KEY(k_handId, "handId"); KEY(k_type, "type"); KEY(k_palmPosition, "palmPosition");
    KEY(k_palmNormal, "palmNormal"); KEY(k_direction, "direction"); KEY(k_palmVelocity, "palmVelocity");
    KEY(k_confidence, "confidence"); KEY(k_grabStrength, "grabStrength"); KEY(k_pinchStrength, "pinchStrength");
    KEY(k_mcp, "mcpPosition"); KEY(k_pip, "pipPosition"); KEY(k_dip, "dipPosition");
    KEY(k_btip, "btipPosition"); KEY(k_tip, "tipPosition"); KEY(k_carp, "carpPosition");
    KEY(k_bases, "bases"); KEY(k_extended, "extended"); KEY(s_right, "right"); KEY(s_left, "left");
#undef KEY
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    /* the data block's layout, for the test that it matches vgrasp.leap.frame.FAST_LAYOUT */
    PyObject *layout = Py_BuildValue("{sisisisisisisisisisi}", "palm_position", O_POS, "palm_normal", O_NORMAL,
                                     "palm_direction", O_DIR, "palm_velocity", O_VEL, "joints", O_JOINTS,
                                     "palm2world", O_P2W, "palm_quat", O_QUAT, "carp", O_CARP, "bases", O_BASES,
                                     "size", N_DATA);
    if (layout == NULL || PyModule_AddObject(m, "LAYOUT", layout) < 0) {
        Py_XDECREF(layout);
        Py_DECREF(m);
        return NULL;
    }
#ifndef VGRASP_ACCEL_SOURCE_HASH
#define VGRASP_ACCEL_SOURCE_HASH ""
#endif
    /* the hash of this file when it was built (setup.py), so a stale build can be recognised */
    if (PyModule_AddStringConstant(m, "SOURCE_HASH", VGRASP_ACCEL_SOURCE_HASH) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
