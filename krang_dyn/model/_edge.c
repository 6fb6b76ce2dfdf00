/*
 * krang_dyn.model._edge: the fast test at the edge of WheeledRobot, in C.
 *
 * A public method of WheeledRobot costs one Pinocchio call plus its Python
 * work: the argument tests, B tau, the copy of q's tree joints into the speed
 * model's configuration, the turning term written into that model's gravity.
 * On these small models that work is a third of the call.  An Edge does it
 * here, then calls the very Pinocchio function the Python core calls, with the
 * same arguments (krang_dyn/model/core.py, SpeedModelCore), so the numbers are
 * the core's (built without fused multiply-adds, see setup.py; B tau is summed
 * in its own order, so forward dynamics agree to round-off).
 *
 * The simulator's plain RK4 step (rk4_step) runs here too: its stages' arithmetic, which in Python cost
 * as much as their Pinocchio calls, around the same calls (the core's aba, Pinocchio's integrate and
 * dDifference, given in its context).
 *
 * An Edge only accepts: every method returns None unless each argument is an
 * exact numpy.ndarray of float64 in native byte order, C-contiguous, of the
 * expected shape, finite and within krang_dyn.checks.MAGNITUDE_LIMIT, and (q) with every (cos, sin) pair of unit norm
 * within half the tolerance (Pinocchio's test, with room for the last bit).  On None the robot takes its Python path, which
 * converts what it can and raises the named error of krang_dyn.errors for the
 * rest.  Nothing here raises for a bad argument, so no error text lives here.
 *
 * An Edge built without a factory has the tests alone (is_configuration,
 * is_state, is_input) and refuses every evaluation: the projection path's robots, whose
 * core computes in Python, use one so.
 *
 * Threads: the per-thread Pinocchio objects come from a threading.local (the
 * core's): attribute "edge" holds this thread's tuple
 * (speed_model, speed_data, q_speed, gravity_linear, data), made on first use by
 * the factory.  Every call holds the GIL throughout, as Pinocchio's own do.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>
#define NPY_NO_DEPRECATED_API NPY_1_22_API_VERSION
#include <numpy/arrayobject.h>

enum { FN_ABA, FN_CRBA, FN_NLE, FN_GRAVITY, FN_FRAME_JACOBIAN, FN_ABA_DERIVATIVES, FN_COUNT };
enum { WS_SPEED_MODEL, WS_SPEED_DATA, WS_Q_SPEED, WS_GRAVITY, WS_DATA, WS_SIZE };

typedef struct {
    PyObject_HEAD
    PyObject *local;      /* threading.local whose attribute "edge" is this thread's workspace tuple */
    PyObject *factory;    /* () -> workspace tuple, for a thread's first call */
    PyObject *model;      /* the full Pinocchio model (read, never written) */
    PyObject *functions[FN_COUNT];
    PyObject *convention; /* pin.Convention.WORLD, for aba and crba */
    int ready;            /* 0: refuses everything; TESTS: is_*; EVALUATION: every method (set last by init) */
    unsigned long generation;  /* bumped by each __init__: a call that ran Python (the factory) checks it */
    npy_intp nq, nv, n_speeds, n_torques;
    npy_intp n_pairs, *pairs;          /* (cos, sin) indices into q, 2 * n_pairs entries */
    npy_intp n_tree, *tree_q;          /* q indices copied into q_speed[2:] */
    double *input_matrix;              /* B, row-major, n_speeds x n_torques */
    npy_intp *speed_columns;           /* columns of the full Jacobian that are J S for frames off the wheels */
    npy_intp n_frames;
    char *on_wheels;                   /* per frame id: 1 if a wheel carries it (J S is then not a take) */
    double gravity_y, tolerance;
} Edge;

enum { TESTS = 1, EVALUATION = 2 };

static PyObject *str_edge;

/* ---- the acceptance tests ---------------------------------------------------- */

/* An exact ndarray of native float64, shape (size,), C-contiguous and aligned: what C may read as double[size]. */
static int is_layout(PyObject *value, npy_intp size)
{
    PyArrayObject *array = (PyArrayObject *)value;
    return Py_TYPE(value) == &PyArray_Type && PyArray_TYPE(array) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(array)
           && PyArray_NDIM(array) == 1 && PyArray_DIM(array, 0) == size && PyArray_IS_C_CONTIGUOUS(array)
           && PyArray_ISALIGNED(array);
}

/* krang_dyn.checks.MAGNITUDE_LIMIT: beyond it the dynamics overflow (a test holds the two equal). */
#define MAGNITUDE_LIMIT 1e100

/* is_layout, and every entry finite and of magnitude at most MAGNITUDE_LIMIT. */
static int is_plain(PyObject *value, npy_intp size)
{
    if (!is_layout(value, size))
        return 0;
    const double *x = (const double *)PyArray_DATA((PyArrayObject *)value);
    for (npy_intp i = 0; i < size; ++i)
        if (!(fabs(x[i]) <= MAGNITUDE_LIMIT))  /* false for NaN and the infinities too */
            return 0;
    return 1;
}

static int is_plain_q(const Edge *self, PyObject *q)
{
    if (self->ready < TESTS || !is_plain(q, self->nq))
        return 0;
    const double *x = (const double *)PyArray_DATA((PyArrayObject *)q);
    for (npy_intp k = 0; k < self->n_pairs; ++k) {
        double c = x[self->pairs[2 * k]], s = x[self->pairs[2 * k + 1]];
        /* Pinocchio refuses |norm - 1| >= tolerance; |c^2 + s^2 - 1| < tolerance bounds |norm - 1| by about
         * half of it, so that the last bit of either norm cannot let through what Pinocchio refuses. */
        if (!(fabs(c * c + s * s - 1.0) < self->tolerance))
            return 0;
    }
    return 1;
}

/* ---- the thread's Pinocchio objects ---------------------------------------------- */

static int writeable_vector(PyObject *value, npy_intp size)
{
    PyArrayObject *array = (PyArrayObject *)value;
    return PyArray_CheckExact(value) && PyArray_TYPE(array) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(array)
           && PyArray_NDIM(array) == 1 && PyArray_DIM(array, 0) == size && PyArray_ISCARRAY(array);
}

static int valid_workspace(const Edge *self, PyObject *tuple)
{
    return PyTuple_CheckExact(tuple) && PyTuple_GET_SIZE(tuple) == WS_SIZE
           && writeable_vector(PyTuple_GET_ITEM(tuple, WS_Q_SPEED), self->n_tree + 2)
           && writeable_vector(PyTuple_GET_ITEM(tuple, WS_GRAVITY), 3);
}

/* A new reference to this thread's workspace tuple, or NULL with an exception set. */
static PyObject *workspace(Edge *self)
{
    PyObject *tuple = PyObject_GetAttr(self->local, str_edge);
    if (tuple == NULL) {
        if (!PyErr_ExceptionMatches(PyExc_AttributeError))
            return NULL;
        PyErr_Clear();
        tuple = PyObject_CallNoArgs(self->factory);
        if (tuple == NULL)
            return NULL;
        if (!valid_workspace(self, tuple)) {  /* once per thread: what the writes below rely on */
            Py_DECREF(tuple);
            PyErr_SetString(PyExc_RuntimeError, "_edge: the factory must return (speed_model, speed_data, "
                                                "q_speed (float64, 2 + len(tree_q)), gravity_linear (float64, 3), "
                                                "data), the arrays writeable and contiguous");
            return NULL;
        }
    }
    else if (!PyTuple_CheckExact(tuple) || PyTuple_GET_SIZE(tuple) != WS_SIZE) {
        Py_DECREF(tuple);
        PyErr_SetString(PyExc_RuntimeError, "_edge: local.edge is not the factory's tuple");
        return NULL;
    }
    return tuple;
}

/* Write q's tree joints into q_speed[2:] and the gravity's y component (no turning term if speeds is NULL). */
static void load_speed_state(const Edge *self, PyObject *ws, PyObject *q, PyObject *speeds)
{
    const double *x = (const double *)PyArray_DATA((PyArrayObject *)q);
    double *q_speed = (double *)PyArray_DATA((PyArrayObject *)PyTuple_GET_ITEM(ws, WS_Q_SPEED)) + 2;
    for (npy_intp i = 0; i < self->n_tree; ++i)
        q_speed[i] = x[self->tree_q[i]];
    PyArrayObject *gravity = (PyArrayObject *)PyTuple_GET_ITEM(ws, WS_GRAVITY);
    double turning = 0.0;
    if (speeds != NULL) {
        const double *u = (const double *)PyArray_DATA((PyArrayObject *)speeds);
        turning = u[0] * u[1];
    }
    *(double *)PyArray_GETPTR1(gravity, 1) = self->gravity_y - turning;
}

static PyObject *call(PyObject *function, PyObject *const *args, size_t n)
{
    return PyObject_Vectorcall(function, args, n, NULL);
}

/* This thread's workspace for an evaluation, with the generation it was taken at in *generation.  NULL with
 * an error set, or NULL without one where the edge is, or became in the factory's Python, an edge of tests
 * only or another edge: the caller then returns None. */
static PyObject *evaluation_workspace(Edge *self, unsigned long *generation)
{
    if (self->ready < EVALUATION)  /* re-initialized by Python a caller ran (an edge of tests only) */
        return NULL;
    *generation = self->generation;
    PyObject *ws = workspace(self);
    if (ws != NULL && (self->generation != *generation || self->ready < EVALUATION)) {  /* the factory did */
        Py_DECREF(ws);
        return NULL;
    }
    return ws;
}

/* functions[fn](speed_model, speed_data, q_speed, *extra) after loading q's tree joints into q_speed and the
 * gravity (with u's turning term unless speeds is NULL): the core's call, on this thread's objects. */
static PyObject *on_speed_model(Edge *self, int fn, PyObject *q, PyObject *speeds, PyObject *const *extra,
                                size_t n_extra)
{
    unsigned long generation;
    PyObject *ws = evaluation_workspace(self, &generation);
    if (ws == NULL) {
        if (PyErr_Occurred())
            return NULL;
        Py_RETURN_NONE;
    }
    load_speed_state(self, ws, q, speeds);
    PyObject *args[6] = {PyTuple_GET_ITEM(ws, WS_SPEED_MODEL), PyTuple_GET_ITEM(ws, WS_SPEED_DATA),
                         PyTuple_GET_ITEM(ws, WS_Q_SPEED)};
    for (size_t k = 0; k < n_extra; ++k)  /* n_extra <= 3: every caller is below */
        args[3 + k] = extra[k];
    PyObject *function = self->functions[fn];
    Py_INCREF(function);
    PyObject *result = call(function, args, 3 + n_extra);
    Py_DECREF(function);
    Py_DECREF(ws);
    return result;
}

/* ---- the methods ------------------------------------------------------------ */

static PyObject *Edge_forward_dynamics(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (self->ready < EVALUATION)  /* an edge of tests only */
        Py_RETURN_NONE;
    if (n != 3) {
        PyErr_SetString(PyExc_TypeError, "forward_dynamics(q, u, tau)");
        return NULL;
    }
    PyObject *q = args[0], *u = args[1], *tau = args[2];
    if (!is_plain(tau, self->n_torques) || !is_plain(u, self->n_speeds) || !is_plain_q(self, q))
        Py_RETURN_NONE;
    npy_intp n_speeds = self->n_speeds;
    PyObject *forces = PyArray_SimpleNew(1, &n_speeds, NPY_DOUBLE);
    if (forces == NULL)
        return NULL;
    double *f = (double *)PyArray_DATA((PyArrayObject *)forces);
    const double *t = (const double *)PyArray_DATA((PyArrayObject *)tau);
    for (npy_intp i = 0; i < n_speeds; ++i) {
        const double *row = self->input_matrix + i * self->n_torques;
        double sum = 0.0;
        for (npy_intp j = 0; j < self->n_torques; ++j)
            sum += row[j] * t[j];
        f[i] = sum;
    }
    PyObject *extra[] = {u, forces, self->convention};
    PyObject *result = on_speed_model(self, FN_ABA, q, u, extra, 3);
    Py_DECREF(forces);
    return result;
}

static PyObject *Edge_accelerations(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (self->ready < EVALUATION)
        Py_RETURN_NONE;
    if (n != 3) {
        PyErr_SetString(PyExc_TypeError, "accelerations(q, u, generalized_forces)");
        return NULL;
    }
    PyObject *q = args[0], *u = args[1], *forces = args[2];
    /* the core's call: its caller vouches for the values, so only what C reads is tested */
    if (!is_layout(forces, self->n_speeds) || !is_layout(u, self->n_speeds) || !is_layout(q, self->nq))
        Py_RETURN_NONE;
    PyObject *extra[] = {u, forces, self->convention};
    return on_speed_model(self, FN_ABA, q, u, extra, 3);
}

/* ---- the simulator's plain RK4 step ----------------------------------------------- */

enum { RK_MODEL, RK_ROOT, RK_INTEGRATE, RK_D_DIFFERENCE, RK_ARG1, RK_S, RK_ROOT_NQ, RK_ROOT_NV, RK_SIZE };

/* A fresh (size,) float64 array holding a + c b (b NULL: a alone). */
static PyObject *combination(const double *a, double c, const double *b, npy_intp size)
{
    PyObject *out = PyArray_SimpleNew(1, &size, NPY_DOUBLE);
    if (out == NULL)
        return NULL;
    double *x = (double *)PyArray_DATA((PyArrayObject *)out);
    for (npy_intp i = 0; i < size; ++i)
        x[i] = b == NULL ? a[i] : a[i] + c * b[i];
    return out;
}

/* A fresh (size,) float64 array holding c a. */
static PyObject *scaled(double c, const double *a, npy_intp size)
{
    PyObject *out = PyArray_SimpleNew(1, &size, NPY_DOUBLE);
    if (out == NULL)
        return NULL;
    double *x = (double *)PyArray_DATA((PyArrayObject *)out);
    for (npy_intp i = 0; i < size; ++i)
        x[i] = c * a[i];
    return out;
}

/* integrate(model, q, dq) of the context: a fresh configuration, or NULL (an error set). */
static PyObject *integrate(PyObject *context, PyObject *q, PyObject *dq, npy_intp nq)
{
    PyObject *args[] = {PyTuple_GET_ITEM(context, RK_MODEL), q, dq};
    PyObject *result = call(PyTuple_GET_ITEM(context, RK_INTEGRATE), args, 3);
    if (result != NULL && !is_layout(result, nq)) {
        Py_DECREF(result);
        PyErr_SetString(PyExc_TypeError, "_edge.rk4_step: integrate must return a float64 (nq,) array");
        return NULL;
    }
    return result;
}

/* x = S u, then its root block through dDifference(root, base, q[:root_nq], ARG1): the chart velocity at q. */
static int chart_velocity(PyObject *context, PyObject *base, PyObject *q, const double *u, double *x, npy_intp nv,
                          npy_intp n, npy_intp root_nq, npy_intp root_nv)
{
    PyArrayObject *S = (PyArrayObject *)PyTuple_GET_ITEM(context, RK_S);
    const double *s = (const double *)PyArray_DATA(S);
    for (npy_intp i = 0; i < nv; ++i) {
        double sum = 0.0;
        for (npy_intp j = 0; j < n; ++j)
            sum += s[i * n + j] * u[j];
        x[i] = sum;
    }
    PyObject *q_root = combination((const double *)PyArray_DATA((PyArrayObject *)q), 0.0, NULL, root_nq);
    if (q_root == NULL)
        return -1;
    PyObject *args[] = {PyTuple_GET_ITEM(context, RK_ROOT), base, q_root, PyTuple_GET_ITEM(context, RK_ARG1)};
    PyObject *J = call(PyTuple_GET_ITEM(context, RK_D_DIFFERENCE), args, 4);
    Py_DECREF(q_root);
    if (J == NULL)
        return -1;
    PyArrayObject *block = (PyArrayObject *)J;
    if (!PyArray_Check(J) || PyArray_TYPE(block) != NPY_DOUBLE || PyArray_NDIM(block) != 2
        || PyArray_DIM(block, 0) != root_nv || PyArray_DIM(block, 1) != root_nv) {
        Py_DECREF(J);
        PyErr_SetString(PyExc_TypeError, "_edge.rk4_step: dDifference must return a float64 (root nv, root nv) array");
        return -1;
    }
    double head[6];  /* the root's block: at most a free flyer's six */
    for (npy_intp i = 0; i < root_nv; ++i) {
        double sum = 0.0;
        for (npy_intp j = 0; j < root_nv; ++j)
            sum += *(const double *)PyArray_GETPTR2(block, i, j) * x[j];
        head[i] = sum;
    }
    memcpy(x, head, root_nv * sizeof(double));
    Py_DECREF(J);
    return 0;
}

static PyObject *Edge_rk4_step(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (self->ready < EVALUATION)
        Py_RETURN_NONE;
    if (n != 7) {
        PyErr_SetString(PyExc_TypeError, "rk4_step(q, u, forces, dt, k1, v1, context)");
        return NULL;
    }
    PyObject *q = args[0], *u = args[1], *forces = args[2], *k1 = args[4], *v1 = args[5], *context = args[6];
    npy_intp nq = self->nq, nv = self->nv, n_speeds = self->n_speeds;
    /* The context's functions may run Python that re-initializes this edge: after each of them the step
     * checks the generation and, if it changed, returns None (nothing was written; the Python step runs). */
    unsigned long generation = self->generation;
    double dt = PyFloat_AsDouble(args[3]);
    if (dt == -1.0 && PyErr_Occurred())
        return NULL;
    if (!PyTuple_CheckExact(context) || PyTuple_GET_SIZE(context) != RK_SIZE)
        Py_RETURN_NONE;
    npy_intp root_nq = PyLong_AsSsize_t(PyTuple_GET_ITEM(context, RK_ROOT_NQ));
    npy_intp root_nv = PyLong_AsSsize_t(PyTuple_GET_ITEM(context, RK_ROOT_NV));
    if (PyErr_Occurred())
        return NULL;
    PyArrayObject *S = (PyArrayObject *)PyTuple_GET_ITEM(context, RK_S);
    if (!is_layout(q, nq) || !is_layout(u, n_speeds) || !is_layout(forces, n_speeds) || !is_layout(k1, n_speeds)
        || !is_layout(v1, nv) || root_nq < 1 || root_nq > nq || root_nv < 1 || root_nv > 6 || root_nv > nv
        || Py_TYPE(S) != &PyArray_Type || PyArray_TYPE(S) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(S)
        || PyArray_NDIM(S) != 2 || PyArray_DIM(S, 0) != nv || PyArray_DIM(S, 1) != n_speeds
        || !PyArray_IS_C_CONTIGUOUS(S) || !PyArray_ISALIGNED(S))
        Py_RETURN_NONE;

    const double *q0 = (const double *)PyArray_DATA((PyArrayObject *)q);
    const double *u0 = (const double *)PyArray_DATA((PyArrayObject *)u);
    const double *f = (const double *)PyArray_DATA((PyArrayObject *)forces);
    double *chart = PyMem_Malloc(4 * nv * sizeof(double) + 3 * n_speeds * sizeof(double) + 1);
    if (chart == NULL)
        return PyErr_NoMemory();
    double *K[4] = {(double *)PyArray_DATA((PyArrayObject *)k1), chart + 4 * nv, chart + 4 * nv + n_speeds,
                    chart + 4 * nv + 2 * n_speeds};
    memcpy(chart, PyArray_DATA((PyArrayObject *)v1), nv * sizeof(double));  /* v itself at the chart's centre */
    PyObject *base = combination(q0, 0.0, NULL, root_nq), *result = NULL;
    if (base == NULL)
        goto done;
    const double c[3] = {0.5 * dt, 0.5 * dt, dt};  /* u_{k+1} = u + c_k k_k, q_{k+1} = q (+) c_k x_k */
    for (int k = 0; k < 3; ++k) {
        PyObject *u_next = combination(u0, c[k], K[k], n_speeds);
        PyObject *step = u_next ? scaled(c[k], chart + k * nv, nv) : NULL;  /* c_k x_k */
        PyObject *q_next = step ? integrate(context, q, step, nq) : NULL;
        Py_XDECREF(step);
        PyObject *udot = NULL;
        int changed = 0;
        if (q_next != NULL && !(changed = self->generation != generation)) {
            PyObject *extra[] = {u_next, forces, self->convention};
            udot = on_speed_model(self, FN_ABA, q_next, u_next, extra, 3);
            if (udot != NULL && !is_layout(udot, n_speeds)) {  /* None: the edge was re-initialized */
                Py_DECREF(udot);
                udot = NULL;
                changed = 1;
            }
        }
        int failed = udot == NULL;
        if (!failed) {
            memcpy(K[k + 1], PyArray_DATA((PyArrayObject *)udot), n_speeds * sizeof(double));
            failed = chart_velocity(context, base, q_next, (const double *)PyArray_DATA((PyArrayObject *)u_next),
                                    chart + (k + 1) * nv, nv, n_speeds, root_nq, root_nv) < 0;
            changed = !failed && self->generation != generation;
            failed = failed || changed;
        }
        Py_XDECREF(udot);
        Py_XDECREF(q_next);
        Py_XDECREF(u_next);
        if (changed) {
            Py_INCREF(Py_None);
            result = Py_None;
            goto done;
        }
        if (failed)
            goto done;
    }
    {
        const double sixth = dt / 6.0, w[4] = {sixth, 2.0 * sixth, 2.0 * sixth, sixth};
        npy_intp nv_ = nv;
        PyObject *dq = PyArray_SimpleNew(1, &nv_, NPY_DOUBLE);
        PyObject *u_end = dq ? PyArray_SimpleNew(1, &n_speeds, NPY_DOUBLE) : NULL;
        if (u_end == NULL) {
            Py_XDECREF(dq);
            goto done;
        }
        double *x = (double *)PyArray_DATA((PyArrayObject *)dq), *v = (double *)PyArray_DATA((PyArrayObject *)u_end);
        for (npy_intp i = 0; i < nv; ++i)
            x[i] = w[0] * chart[i] + w[1] * chart[nv + i] + w[2] * chart[2 * nv + i] + w[3] * chart[3 * nv + i];
        double a[3] = {0.0, 0.0, 0.0}, p1 = 0.0;  /* the stage powers u_k . F, with u_{k+1} = u + c_k k_k */
        for (npy_intp i = 0; i < n_speeds; ++i) {
            v[i] = u0[i] + (w[0] * K[0][i] + w[1] * K[1][i] + w[2] * K[2][i] + w[3] * K[3][i]);
            p1 += u0[i] * f[i];
            for (int k = 0; k < 3; ++k)
                a[k] += K[k][i] * f[i];
        }
        double half = 0.5 * dt;
        double work = sixth * (p1 + 2.0 * (p1 + half * a[0]) + 2.0 * (p1 + half * a[1]) + (p1 + dt * a[2]));
        PyObject *q_end = integrate(context, q, dq, nq);
        Py_DECREF(dq);
        if (q_end == NULL || self->generation != generation) {
            Py_XDECREF(q_end);
            Py_DECREF(u_end);
            if (self->generation != generation) {
                Py_INCREF(Py_None);
                result = Py_None;
            }
            goto done;
        }
        result = Py_BuildValue("(NNd)", q_end, u_end, work);
    }
done:
    Py_XDECREF(base);
    PyMem_Free(chart);
    return result;
}

/* A 2-D native float64 ndarray of shape (rows, cols), aligned, any strides (read through PyArray_GETPTR2);
 * writeable too if asked. */
static int is_matrix(PyObject *value, npy_intp rows, npy_intp cols, int writeable)
{
    PyArrayObject *array = (PyArrayObject *)value;
    return PyArray_Check(value) && PyArray_TYPE(array) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(array)
           && PyArray_NDIM(array) == 2 && PyArray_DIM(array, 0) == rows && PyArray_DIM(array, 1) == cols
           && PyArray_ISALIGNED(array) && (!writeable || PyArray_ISWRITEABLE(array));
}

#define AT(array, i, j) (*(double *)PyArray_GETPTR2((PyArrayObject *)(array), (i), (j)))

/* The core's _aba_derivatives_into (krang_dyn/model/core.py) written into an optimal control knot's
 * f_x (n, 2 n) and f_tau = A^{-1} B (n, n_torques): the same two Pinocchio calls (the gravity of a unit
 * g along y0, then computeABADerivatives with the turning term in the gravity), the copies and the
 * turning term's two column updates here.  f_x's first two columns are not written. */
static PyObject *Edge_state_derivatives_into(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (self->ready < EVALUATION)
        Py_RETURN_NONE;
    if (n != 5) {
        PyErr_SetString(PyExc_TypeError, "state_derivatives_into(q, u, generalized_forces, f_x, f_tau)");
        return NULL;
    }
    PyObject *q = args[0], *u = args[1], *forces = args[2], *f_x = args[3], *f_tau = args[4];
    npy_intp ns = self->n_speeds, nt = self->n_torques;
    /* the core's call: its caller vouches for the values, so only what C reads and writes is tested */
    if (ns < 2 || !is_layout(forces, ns) || !is_layout(u, ns) || !is_layout(q, self->nq)
        || !is_matrix(f_x, ns, 2 * ns, 1) || !is_matrix(f_tau, ns, nt, 1))
        Py_RETURN_NONE;
    unsigned long generation;
    PyObject *ws = evaluation_workspace(self, &generation);
    if (ws == NULL) {
        if (PyErr_Occurred())
            return NULL;
        Py_RETURN_NONE;
    }
    load_speed_state(self, ws, q, NULL);
    PyArrayObject *gravity = (PyArrayObject *)PyTuple_GET_ITEM(ws, WS_GRAVITY);
    double *gravity_y = (double *)PyArray_GETPTR1(gravity, 1), *gravity_z = (double *)PyArray_GETPTR1(gravity, 2);
    double vertical = *gravity_z;
    *gravity_y = 1.0;  /* Q_y: the generalized gravity of a unit gravity along y0 */
    *gravity_z = 0.0;
    PyObject *call_args[5] = {PyTuple_GET_ITEM(ws, WS_SPEED_MODEL), PyTuple_GET_ITEM(ws, WS_SPEED_DATA),
                              PyTuple_GET_ITEM(ws, WS_Q_SPEED), u, forces};
    PyObject *function = self->functions[FN_GRAVITY];
    Py_INCREF(function);
    PyObject *unit = call(function, call_args, 3);
    Py_DECREF(function);
    const double *speeds = (const double *)PyArray_DATA((PyArrayObject *)u);
    *gravity_y = self->gravity_y - speeds[0] * speeds[1];
    *gravity_z = vertical;
    if (unit == NULL) {
        Py_DECREF(ws);
        return NULL;
    }
    PyObject *result = NULL;
    if (is_layout(unit, ns)) {
        function = self->functions[FN_ABA_DERIVATIVES];
        Py_INCREF(function);
        result = call(function, call_args, 5);
        Py_DECREF(function);
    }
    else
        PyErr_SetString(PyExc_RuntimeError, "_edge: computeGeneralizedGravity returned no (n_speeds,) float64 array");
    Py_DECREF(ws);
    if (result == NULL) {
        Py_DECREF(unit);
        return NULL;
    }
    if (self->generation != generation || self->ready < EVALUATION) {  /* re-initialized: its B may be gone */
        Py_DECREF(result);
        Py_DECREF(unit);
        Py_RETURN_NONE;
    }
    if (!PyTuple_Check(result) || PyTuple_GET_SIZE(result) != 3 || !is_matrix(PyTuple_GET_ITEM(result, 0), ns, ns, 0)
        || !is_matrix(PyTuple_GET_ITEM(result, 1), ns, ns, 0) || !is_matrix(PyTuple_GET_ITEM(result, 2), ns, ns, 0)) {
        Py_DECREF(result);
        Py_DECREF(unit);
        PyErr_SetString(PyExc_RuntimeError, "_edge: computeABADerivatives returned no three (n_speeds, n_speeds) "
                                            "float64 arrays");
        return NULL;
    }
    PyObject *ddq_dq = PyTuple_GET_ITEM(result, 0), *ddq_dv = PyTuple_GET_ITEM(result, 1),
             *minv = PyTuple_GET_ITEM(result, 2);
    const double *q_y = (const double *)PyArray_DATA((PyArrayObject *)unit);
    for (npy_intp i = 0; i < ns; ++i) {
        for (npy_intp j = 2; j < ns; ++j)
            AT(f_x, i, j) = AT(ddq_dq, i, j);
        for (npy_intp j = 0; j < ns; ++j)
            AT(f_x, i, ns + j) = AT(ddq_dv, i, j);
        double correction = 0.0;  /* (A^{-1} Q_y)_i */
        for (npy_intp k = 0; k < ns; ++k)
            correction += AT(minv, i, k) * q_y[k];
        AT(f_x, i, ns) += speeds[1] * correction;  /* d g_y / d xdot = -psidot, d udot / d g_y = -A^{-1} Q_y */
        AT(f_x, i, ns + 1) += speeds[0] * correction;
        for (npy_intp j = 0; j < nt; ++j) {
            double sum = 0.0;
            for (npy_intp k = 0; k < ns; ++k)
                sum += AT(minv, i, k) * self->input_matrix[k * nt + j];
            AT(f_tau, i, j) = sum;
        }
    }
    Py_DECREF(result);
    Py_DECREF(unit);
    Py_RETURN_TRUE;
}

static PyObject *Edge_mass_matrix(Edge *self, PyObject *q)
{
    if (self->ready < EVALUATION)  /* an edge of tests only */
        Py_RETURN_NONE;
    if (!is_plain_q(self, q))
        Py_RETURN_NONE;
    return on_speed_model(self, FN_CRBA, q, NULL, &self->convention, 1);
}

static PyObject *Edge_gravity(Edge *self, PyObject *q)
{
    if (self->ready < EVALUATION)  /* an edge of tests only */
        Py_RETURN_NONE;
    if (!is_plain_q(self, q))
        Py_RETURN_NONE;
    return on_speed_model(self, FN_GRAVITY, q, NULL, NULL, 0);
}

static PyObject *Edge_nonlinear_effects(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (self->ready < EVALUATION)  /* an edge of tests only */
        Py_RETURN_NONE;
    if (n != 2) {
        PyErr_SetString(PyExc_TypeError, "nonlinear_effects(q, u)");
        return NULL;
    }
    PyObject *q = args[0], *u = args[1];
    if (!is_plain(u, self->n_speeds) || !is_plain_q(self, q))
        Py_RETURN_NONE;
    return on_speed_model(self, FN_NLE, q, u, &u, 1);
}

static PyObject *Edge_frame_jacobian(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (self->ready < EVALUATION)  /* an edge of tests only */
        Py_RETURN_NONE;
    if (n != 3) {
        PyErr_SetString(PyExc_TypeError, "frame_jacobian(q, frame_id, reference)");
        return NULL;
    }
    PyObject *q = args[0], *frame = args[1], *reference = args[2];
    if (!PyLong_CheckExact(frame))
        Py_RETURN_NONE;
    Py_ssize_t frame_id = PyLong_AsSsize_t(frame);
    if (frame_id < 0 || frame_id >= self->n_frames || self->on_wheels[frame_id] || !is_plain_q(self, q)) {
        PyErr_Clear();  /* an int too large for Py_ssize_t: the Python path decides */
        Py_RETURN_NONE;
    }
    unsigned long generation;
    PyObject *ws = evaluation_workspace(self, &generation);
    if (ws == NULL) {
        if (PyErr_Occurred())
            return NULL;
        Py_RETURN_NONE;
    }
    PyObject *function = self->functions[FN_FRAME_JACOBIAN];
    PyObject *call_args[] = {self->model, PyTuple_GET_ITEM(ws, WS_DATA), q, frame, reference};
    Py_INCREF(function);
    PyObject *full = call(function, call_args, 5);
    Py_DECREF(function);
    Py_DECREF(ws);
    if (full == NULL)
        return NULL;
    PyArrayObject *J = (PyArrayObject *)full;
    if (!PyArray_Check(full) || PyArray_TYPE(J) != NPY_DOUBLE || PyArray_NDIM(J) != 2 || PyArray_DIM(J, 0) != 6
        || PyArray_DIM(J, 1) != self->nv) {
        Py_DECREF(full);
        PyErr_SetString(PyExc_RuntimeError, "_edge: computeFrameJacobian returned no (6, nv) float64 array");
        return NULL;
    }
    npy_intp dims[2] = {6, self->n_speeds};
    PyObject *result = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
    if (result != NULL) {
        double *out = (double *)PyArray_DATA((PyArrayObject *)result);
        for (npy_intp r = 0; r < 6; ++r)
            for (npy_intp c = 0; c < self->n_speeds; ++c)
                out[r * self->n_speeds + c] = *(const double *)PyArray_GETPTR2(J, r, self->speed_columns[c]);
    }
    Py_DECREF(full);
    return result;
}

static PyObject *Edge_is_configuration(Edge *self, PyObject *q)
{
    return PyBool_FromLong(is_plain_q(self, q));
}

static PyObject *Edge_is_state(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (n != 2) {
        PyErr_SetString(PyExc_TypeError, "is_state(q, u)");
        return NULL;
    }
    return PyBool_FromLong(is_plain(args[1], self->n_speeds) && is_plain_q(self, args[0]));
}

static PyObject *Edge_is_input(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (n != 3) {
        PyErr_SetString(PyExc_TypeError, "is_input(q, u, tau)");
        return NULL;
    }
    return PyBool_FromLong(is_plain(args[2], self->n_torques) && is_plain(args[1], self->n_speeds)
                           && is_plain_q(self, args[0]));
}

/* ---- construction ------------------------------------------------------------ */

/* A malloc'd copy of a 1-d integer sequence, its length in *size; NULL with an exception on error. */
static npy_intp *index_copy(PyObject *sequence, npy_intp *size)
{
    PyArrayObject *array = (PyArrayObject *)PyArray_FROMANY(sequence, NPY_INTP, 1, 1, NPY_ARRAY_IN_ARRAY);
    if (array == NULL)
        return NULL;
    *size = PyArray_DIM(array, 0);
    npy_intp *copy = PyMem_Malloc((*size + 1) * sizeof(npy_intp));
    if (copy == NULL) {
        Py_DECREF(array);
        PyErr_NoMemory();
        return NULL;
    }
    for (npy_intp i = 0; i < *size; ++i)
        copy[i] = *(npy_intp *)PyArray_GETPTR1(array, i);
    Py_DECREF(array);
    return copy;
}

static void release_fields(Edge *state);

/* 1 if every index is in [0, bound), else 0 with a ValueError naming the argument. */
static int in_range(const npy_intp *indices, npy_intp count, npy_intp bound, const char *name)
{
    for (npy_intp i = 0; i < count; ++i)
        if (indices[i] < 0 || indices[i] >= bound) {
            PyErr_Format(PyExc_ValueError, "_edge: %s[%zd] = %zd is outside [0, %zd)", name, (Py_ssize_t)i,
                         (Py_ssize_t)indices[i], (Py_ssize_t)bound);
            return 0;
        }
    return 1;
}

/* model.<name> as a positive Py_ssize_t, or -1 with an exception set. */
static Py_ssize_t positive_attribute(PyObject *model, const char *name)
{
    PyObject *value = PyObject_GetAttrString(model, name);
    Py_ssize_t result = value ? PyLong_AsSsize_t(value) : -1;
    Py_XDECREF(value);
    if (result < 1 && !PyErr_Occurred())
        PyErr_Format(PyExc_ValueError, "_edge: model.%s must be positive", name);
    return result < 1 ? -1 : result;
}

/* Fill `fresh` (zeroed, not a Python object: only its fields are used) from the arguments; 0 or -1. */
static int build(Edge *fresh, PyObject *args, PyObject *kwargs)
{
    static char *names[] = {"nq", "n_speeds", "n_torques", "pairs", "tolerance", "local", "factory", "model",
                            "functions", "convention", "tree_q", "input_matrix", "speed_columns", "on_wheels",
                            "gravity_y", NULL};
    PyObject *pairs, *local = NULL, *factory = NULL, *model = NULL, *functions = NULL, *convention = NULL,
                     *tree_q = NULL, *input_matrix = NULL, *speed_columns = NULL, *on_wheels = NULL;
    Py_ssize_t nq, n_speeds, n_torques;
    double tolerance, gravity_y = NAN;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "nnnOd|$OOOO!OOOOOd", names, &nq, &n_speeds, &n_torques, &pairs,
                                     &tolerance, &local, &factory, &model, &PyTuple_Type, &functions, &convention,
                                     &tree_q, &input_matrix, &speed_columns, &on_wheels, &gravity_y))
        return -1;
    if (nq < 1 || n_speeds < 1 || n_torques < 0 || !(tolerance > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "_edge: nq and n_speeds must be positive, n_torques not negative, "
                                          "tolerance positive");
        return -1;
    }
    fresh->nq = nq;
    fresh->n_speeds = n_speeds;
    fresh->n_torques = n_torques;
    fresh->tolerance = tolerance;
    npy_intp n_pair_entries;
    fresh->pairs = index_copy(pairs, &n_pair_entries);
    if (fresh->pairs == NULL || !in_range(fresh->pairs, n_pair_entries, nq, "pairs"))
        return -1;
    if (n_pair_entries % 2) {
        PyErr_SetString(PyExc_ValueError, "_edge: pairs must hold (cos, sin) index pairs");
        return -1;
    }
    fresh->n_pairs = n_pair_entries / 2;
    if (factory == NULL) {  /* the tests alone: every evaluation is refused */
        fresh->ready = TESTS;
        return 0;
    }

    /* the evaluation on the speed model: every keyword is needed */
    if (local == NULL || model == NULL || functions == NULL || convention == NULL || tree_q == NULL
        || input_matrix == NULL || speed_columns == NULL || on_wheels == NULL || isnan(gravity_y)
        || PyTuple_GET_SIZE(functions) != FN_COUNT) {
        PyErr_SetString(PyExc_ValueError, "_edge: with a factory, give local, model, functions (aba, crba, "
                                          "nonLinearEffects, computeGeneralizedGravity, computeFrameJacobian, "
                                          "computeABADerivatives), "
                                          "convention, tree_q, input_matrix, speed_columns, on_wheels and gravity_y");
        return -1;
    }
    Py_ssize_t n_model_frames = positive_attribute(model, "nframes");
    fresh->nv = n_model_frames < 0 ? -1 : positive_attribute(model, "nv");
    if (fresh->nv < 0)
        return -1;
    npy_intp n_columns;
    fresh->tree_q = index_copy(tree_q, &fresh->n_tree);
    if (fresh->tree_q == NULL || !in_range(fresh->tree_q, fresh->n_tree, nq, "tree_q"))
        return -1;
    fresh->speed_columns = index_copy(speed_columns, &n_columns);
    if (fresh->speed_columns == NULL || !in_range(fresh->speed_columns, n_columns, fresh->nv, "speed_columns"))
        return -1;
    PyArrayObject *B = (PyArrayObject *)PyArray_FROMANY(input_matrix, NPY_DOUBLE, 2, 2, NPY_ARRAY_IN_ARRAY);
    PyArrayObject *wheels = B ? (PyArrayObject *)PyArray_FROMANY(on_wheels, NPY_BOOL, 1, 1, NPY_ARRAY_IN_ARRAY)
                              : NULL;
    if (wheels == NULL) {
        Py_XDECREF(B);
        return -1;
    }
    int consistent = PyArray_DIM(B, 0) == n_speeds && PyArray_DIM(B, 1) == n_torques && n_columns == n_speeds
                     && PyArray_DIM(wheels, 0) == n_model_frames;
    fresh->n_frames = PyArray_DIM(wheels, 0);
    fresh->input_matrix = consistent ? PyMem_Malloc(n_speeds * n_torques * sizeof(double) + 1) : NULL;
    fresh->on_wheels = consistent ? PyMem_Malloc(fresh->n_frames + 1) : NULL;
    if (fresh->input_matrix != NULL && fresh->on_wheels != NULL) {
        memcpy(fresh->input_matrix, PyArray_DATA(B), n_speeds * n_torques * sizeof(double));
        memcpy(fresh->on_wheels, PyArray_DATA(wheels), fresh->n_frames);
    }
    Py_DECREF(B);
    Py_DECREF(wheels);
    if (!consistent) {
        PyErr_SetString(PyExc_ValueError, "_edge: input_matrix must be (n_speeds, n_torques), speed_columns "
                                          "(n_speeds,), on_wheels (model.nframes,)");
        return -1;
    }
    if (fresh->input_matrix == NULL || fresh->on_wheels == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    fresh->gravity_y = gravity_y;
    Py_INCREF(local); fresh->local = local;
    Py_INCREF(model); fresh->model = model;
    Py_INCREF(convention); fresh->convention = convention;
    for (int k = 0; k < FN_COUNT; ++k) {
        fresh->functions[k] = PyTuple_GET_ITEM(functions, k);
        Py_INCREF(fresh->functions[k]);
    }
    Py_INCREF(factory); fresh->factory = factory;
    fresh->ready = EVALUATION;
    return 0;
}

/* The fields after PyObject_HEAD: what build() fills and an init swaps in whole. */
#define FIELDS_OFFSET offsetof(Edge, local)  /* the first field after PyObject_HEAD */
#define FIELDS_SIZE (sizeof(Edge) - FIELDS_OFFSET)

static int Edge_init(Edge *self, PyObject *args, PyObject *kwargs)
{
    /* Refuse at once, before any Python runs (argument conversion may): a failed init refuses everything,
     * and a call in progress on this edge sees the generation change. */
    self->ready = 0;
    unsigned long generation = ++self->generation;
    Edge fresh, old;
    memset(&fresh, 0, sizeof fresh);
    if (build(&fresh, args, kwargs) < 0) {
        release_fields(&fresh);
        return -1;
    }
    /* No Python runs from here to the swap: the edge goes from its old fields to the new ones at once. */
    memcpy((char *)&old + FIELDS_OFFSET, (char *)self + FIELDS_OFFSET, FIELDS_SIZE);
    memcpy((char *)self + FIELDS_OFFSET, (char *)&fresh + FIELDS_OFFSET, FIELDS_SIZE);
    self->generation = generation;
    release_fields(&old);  /* may run Python (the old references' finalizers): self is whole by now */
    return 0;
}

static int Edge_traverse(Edge *self, visitproc visit, void *arg)
{
    Py_VISIT(self->local);
    Py_VISIT(self->factory);
    Py_VISIT(self->model);
    Py_VISIT(self->convention);
    for (int k = 0; k < FN_COUNT; ++k)
        Py_VISIT(self->functions[k]);
    return 0;
}

static int Edge_clear(Edge *self)
{
    self->ready = 0;  /* no evaluation without its references */
    Py_CLEAR(self->local);
    Py_CLEAR(self->factory);
    Py_CLEAR(self->model);
    Py_CLEAR(self->convention);
    for (int k = 0; k < FN_COUNT; ++k)
        Py_CLEAR(self->functions[k]);
    return 0;
}

/* Drop the references and buffers of an edge's fields (an old or a half-built set, or at dealloc). */
static void release_fields(Edge *state)
{
    Edge_clear(state);  /* the references; then the buffers */
    PyMem_Free(state->pairs);
    PyMem_Free(state->tree_q);
    PyMem_Free(state->speed_columns);
    PyMem_Free(state->input_matrix);
    PyMem_Free(state->on_wheels);
    state->pairs = state->tree_q = state->speed_columns = NULL;
    state->input_matrix = NULL;
    state->on_wheels = NULL;
    state->n_pairs = state->n_tree = state->n_frames = 0;
}

static void Edge_dealloc(Edge *self)
{
    PyObject_GC_UnTrack(self);
    release_fields(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyMethodDef Edge_methods[] = {
    {"forward_dynamics", (PyCFunction)(void (*)(void))Edge_forward_dynamics, METH_FASTCALL,
     "forward_dynamics(q, u, tau) -> udot (n_speeds,) or None"},
    {"accelerations", (PyCFunction)(void (*)(void))Edge_accelerations, METH_FASTCALL,
     "accelerations(q, u, generalized_forces) -> udot (n_speeds,) or None"},
    {"state_derivatives_into", (PyCFunction)(void (*)(void))Edge_state_derivatives_into, METH_FASTCALL,
     "state_derivatives_into(q, u, generalized_forces, f_x, f_tau) -> True, or None (nothing written)"},
    {"rk4_step", (PyCFunction)(void (*)(void))Edge_rk4_step, METH_FASTCALL,
     "rk4_step(q, u, forces, dt, k1, v1, context) -> (q_next, u_next, actuator work) or None"},
    {"mass_matrix", (PyCFunction)Edge_mass_matrix, METH_O, "mass_matrix(q) -> A (n_speeds, n_speeds) or None"},
    {"gravity", (PyCFunction)Edge_gravity, METH_O, "gravity(q) -> Q (n_speeds,) or None"},
    {"nonlinear_effects", (PyCFunction)(void (*)(void))Edge_nonlinear_effects, METH_FASTCALL,
     "nonlinear_effects(q, u) -> C u + Q (n_speeds,) or None"},
    {"frame_jacobian", (PyCFunction)(void (*)(void))Edge_frame_jacobian, METH_FASTCALL,
     "frame_jacobian(q, frame_id, reference) -> J S (6, n_speeds) or None"},
    {"is_configuration", (PyCFunction)Edge_is_configuration, METH_O,
     "is_configuration(q) -> True if q passes the fast test"},
    {"is_state", (PyCFunction)(void (*)(void))Edge_is_state, METH_FASTCALL,
     "is_state(q, u) -> True if q and the speed vector u pass the fast test"},
    {"is_input", (PyCFunction)(void (*)(void))Edge_is_input, METH_FASTCALL,
     "is_input(q, u, tau) -> True if q, u and the torque vector tau pass the fast test"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject EdgeType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "krang_dyn.model._edge.Edge",
    .tp_doc = "The fast acceptance test and evaluation of WheeledRobot's hottest public methods.",
    .tp_basicsize = sizeof(Edge),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Edge_init,
    .tp_dealloc = (destructor)Edge_dealloc,
    .tp_traverse = (traverseproc)Edge_traverse,
    .tp_clear = (inquiry)Edge_clear,
    .tp_methods = Edge_methods,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_edge",
    .m_doc = "The fast edge of krang_dyn.model.robot.WheeledRobot (see _edge.pyi).",
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__edge(void)
{
    import_array();
    str_edge = PyUnicode_InternFromString("edge");
    if (str_edge == NULL || PyType_Ready(&EdgeType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    Py_INCREF(&EdgeType);
    if (PyModule_AddObject(m, "Edge", (PyObject *)&EdgeType) < 0) {
        Py_DECREF(&EdgeType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
