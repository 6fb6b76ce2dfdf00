/*
 * krang_dyn.model._edge: the fast test at the edge of WheeledRobot, in C.
 *
 * A public method of WheeledRobot costs one Pinocchio call plus its Python
 * work: the argument tests, B tau, the copy of q's tree joints into the speed
 * model's configuration, the turning term written into that model's gravity.
 * On these small models that work is a third of the call.  An Edge does it
 * here, then calls the very Pinocchio function the Python core calls, with the
 * same arguments (krang_dyn/model/core.py, SpeedModelCore), so the numbers are
 * the core's to the bit.
 *
 * An Edge only accepts: every method returns None unless each argument is an
 * exact numpy.ndarray of float64 in native byte order, C-contiguous, of the
 * expected shape, finite, and (q) with every (cos, sin) pair of unit norm
 * within the tolerance.  On None the robot takes its Python path, which
 * converts what it can and raises the named error of krang_dyn.errors for the
 * rest.  Nothing here raises for a bad argument, so no error text lives here.
 *
 * Threads: the per-thread Pinocchio objects come from a threading.local (the
 * core's): attribute "edge" holds this thread's tuple
 * (speed_model, speed_data, q_speed, gravity_linear, data), made on first use by
 * the factory.  Every call holds the GIL throughout, as Pinocchio's own do.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#define NPY_NO_DEPRECATED_API NPY_1_22_API_VERSION
#include <numpy/arrayobject.h>

enum { FN_ABA, FN_CRBA, FN_NLE, FN_GRAVITY, FN_FRAME_JACOBIAN, FN_COUNT };
enum { WS_SPEED_MODEL, WS_SPEED_DATA, WS_Q_SPEED, WS_GRAVITY, WS_DATA, WS_SIZE };

typedef struct {
    PyObject_HEAD
    PyObject *local;      /* threading.local whose attribute "edge" is this thread's workspace tuple */
    PyObject *factory;    /* () -> workspace tuple, for a thread's first call */
    PyObject *model;      /* the full Pinocchio model (read, never written) */
    PyObject *functions[FN_COUNT];
    PyObject *convention; /* pin.Convention.WORLD, for aba and crba */
    npy_intp nq, n_speeds, n_torques;
    npy_intp n_pairs, *pairs;          /* (cos, sin) indices into q, 2 * n_pairs entries */
    npy_intp n_tree, *tree_q;          /* q indices copied into q_speed[2:] */
    double *input_matrix;              /* B, row-major, n_speeds x n_torques */
    npy_intp *speed_columns;           /* columns of the full Jacobian that are J S for frames off the wheels */
    npy_intp n_frames;
    char *on_wheels;                   /* per frame id: 1 if a wheel carries it (J S is then not a take) */
    double gravity_y, tolerance;
} Edge;

static PyObject *str_edge;

/* ---- the acceptance tests ---------------------------------------------------- */

static int is_plain(PyObject *value, npy_intp size)
{
    PyArrayObject *array = (PyArrayObject *)value;
    if (Py_TYPE(value) != &PyArray_Type || PyArray_TYPE(array) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(array)
        || PyArray_NDIM(array) != 1 || PyArray_DIM(array, 0) != size || !PyArray_IS_C_CONTIGUOUS(array)
        || !PyArray_ISALIGNED(array))
        return 0;
    const double *x = (const double *)PyArray_DATA(array);
    for (npy_intp i = 0; i < size; ++i)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

static int is_plain_q(const Edge *self, PyObject *q)
{
    if (!is_plain(q, self->nq))
        return 0;
    const double *x = (const double *)PyArray_DATA((PyArrayObject *)q);
    for (npy_intp k = 0; k < self->n_pairs; ++k)
        /* Pinocchio's own test: |norm(cos, sin) - 1| within the tolerance (strict here: a subset) */
        if (!(fabs(hypot(x[self->pairs[2 * k]], x[self->pairs[2 * k + 1]]) - 1.0) < self->tolerance))
            return 0;
    return 1;
}

/* ---- the thread's Pinocchio objects ---------------------------------------------- */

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
    }
    if (!PyTuple_CheckExact(tuple) || PyTuple_GET_SIZE(tuple) != WS_SIZE) {
        Py_DECREF(tuple);
        PyErr_SetString(PyExc_RuntimeError, "_edge: the workspace factory must return a 5-tuple");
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

/* ---- the methods ------------------------------------------------------------ */

static PyObject *Edge_forward_dynamics(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (n != 3) {
        PyErr_SetString(PyExc_TypeError, "forward_dynamics(q, u, tau)");
        return NULL;
    }
    PyObject *q = args[0], *u = args[1], *tau = args[2];
    if (!is_plain(tau, self->n_torques) || !is_plain(u, self->n_speeds) || !is_plain_q(self, q))
        Py_RETURN_NONE;
    PyObject *ws = workspace(self);
    if (ws == NULL)
        return NULL;
    npy_intp n_speeds = self->n_speeds;
    PyObject *forces = PyArray_SimpleNew(1, &n_speeds, NPY_DOUBLE);
    if (forces == NULL) {
        Py_DECREF(ws);
        return NULL;
    }
    double *f = (double *)PyArray_DATA((PyArrayObject *)forces);
    const double *t = (const double *)PyArray_DATA((PyArrayObject *)tau);
    for (npy_intp i = 0; i < n_speeds; ++i) {
        const double *row = self->input_matrix + i * self->n_torques;
        double sum = 0.0;
        for (npy_intp j = 0; j < self->n_torques; ++j)
            sum += row[j] * t[j];
        f[i] = sum;
    }
    load_speed_state(self, ws, q, u);
    PyObject *call_args[] = {PyTuple_GET_ITEM(ws, WS_SPEED_MODEL), PyTuple_GET_ITEM(ws, WS_SPEED_DATA),
                             PyTuple_GET_ITEM(ws, WS_Q_SPEED), u, forces, self->convention};
    PyObject *result = call(self->functions[FN_ABA], call_args, 6);
    Py_DECREF(forces);
    Py_DECREF(ws);
    return result;
}

static PyObject *Edge_mass_matrix(Edge *self, PyObject *q)
{
    if (!is_plain_q(self, q))
        Py_RETURN_NONE;
    PyObject *ws = workspace(self);
    if (ws == NULL)
        return NULL;
    load_speed_state(self, ws, q, NULL);
    PyObject *call_args[] = {PyTuple_GET_ITEM(ws, WS_SPEED_MODEL), PyTuple_GET_ITEM(ws, WS_SPEED_DATA),
                             PyTuple_GET_ITEM(ws, WS_Q_SPEED), self->convention};
    PyObject *result = call(self->functions[FN_CRBA], call_args, 4);
    Py_DECREF(ws);
    return result;
}

static PyObject *Edge_gravity(Edge *self, PyObject *q)
{
    if (!is_plain_q(self, q))
        Py_RETURN_NONE;
    PyObject *ws = workspace(self);
    if (ws == NULL)
        return NULL;
    load_speed_state(self, ws, q, NULL);
    PyObject *call_args[] = {PyTuple_GET_ITEM(ws, WS_SPEED_MODEL), PyTuple_GET_ITEM(ws, WS_SPEED_DATA),
                             PyTuple_GET_ITEM(ws, WS_Q_SPEED)};
    PyObject *result = call(self->functions[FN_GRAVITY], call_args, 3);
    Py_DECREF(ws);
    return result;
}

static PyObject *Edge_nonlinear_effects(Edge *self, PyObject *const *args, Py_ssize_t n)
{
    if (n != 2) {
        PyErr_SetString(PyExc_TypeError, "nonlinear_effects(q, u)");
        return NULL;
    }
    PyObject *q = args[0], *u = args[1];
    if (!is_plain(u, self->n_speeds) || !is_plain_q(self, q))
        Py_RETURN_NONE;
    PyObject *ws = workspace(self);
    if (ws == NULL)
        return NULL;
    load_speed_state(self, ws, q, u);
    PyObject *call_args[] = {PyTuple_GET_ITEM(ws, WS_SPEED_MODEL), PyTuple_GET_ITEM(ws, WS_SPEED_DATA),
                             PyTuple_GET_ITEM(ws, WS_Q_SPEED), u};
    PyObject *result = call(self->functions[FN_NLE], call_args, 4);
    Py_DECREF(ws);
    return result;
}

static PyObject *Edge_frame_jacobian(Edge *self, PyObject *const *args, Py_ssize_t n)
{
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
    PyObject *ws = workspace(self);
    if (ws == NULL)
        return NULL;
    PyObject *call_args[] = {self->model, PyTuple_GET_ITEM(ws, WS_DATA), q, frame, reference};
    PyObject *full = call(self->functions[FN_FRAME_JACOBIAN], call_args, 5);
    Py_DECREF(ws);
    if (full == NULL)
        return NULL;
    PyArrayObject *J = (PyArrayObject *)full;
    if (!PyArray_Check(full) || PyArray_TYPE(J) != NPY_DOUBLE || PyArray_NDIM(J) != 2 || PyArray_DIM(J, 0) != 6) {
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

static int Edge_init(Edge *self, PyObject *args, PyObject *kwargs)
{
    static char *names[] = {"local", "factory", "model", "functions", "convention", "nq", "pairs", "tree_q",
                            "input_matrix", "speed_columns", "on_wheels", "gravity_y", "tolerance", NULL};
    PyObject *local, *factory, *model, *functions, *convention, *pairs, *tree_q, *input_matrix, *speed_columns,
        *on_wheels;
    Py_ssize_t nq;
    double gravity_y, tolerance;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOOO!OnOOOOOdd", names, &local, &factory, &model,
                                     &PyTuple_Type, &functions, &convention, &nq, &pairs, &tree_q, &input_matrix,
                                     &speed_columns, &on_wheels, &gravity_y, &tolerance))
        return -1;
    if (PyTuple_GET_SIZE(functions) != FN_COUNT) {
        PyErr_SetString(PyExc_ValueError, "functions: (aba, crba, nonLinearEffects, computeGeneralizedGravity, "
                                          "computeFrameJacobian)");
        return -1;
    }
    npy_intp n_pair_entries, n_columns;
    self->pairs = index_copy(pairs, &n_pair_entries);
    self->tree_q = self->pairs ? index_copy(tree_q, &self->n_tree) : NULL;
    self->speed_columns = self->tree_q ? index_copy(speed_columns, &n_columns) : NULL;
    if (self->speed_columns == NULL)
        return -1;
    self->n_pairs = n_pair_entries / 2;
    self->nq = nq;
    PyArrayObject *B = (PyArrayObject *)PyArray_FROMANY(input_matrix, NPY_DOUBLE, 2, 2, NPY_ARRAY_IN_ARRAY);
    PyArrayObject *wheels = B ? (PyArrayObject *)PyArray_FROMANY(on_wheels, NPY_BOOL, 1, 1, NPY_ARRAY_IN_ARRAY)
                              : NULL;
    if (wheels == NULL) {
        Py_XDECREF(B);
        return -1;
    }
    self->n_speeds = PyArray_DIM(B, 0);
    self->n_torques = PyArray_DIM(B, 1);
    self->n_frames = PyArray_DIM(wheels, 0);
    if (n_columns != self->n_speeds || n_pair_entries % 2) {
        Py_DECREF(B);
        Py_DECREF(wheels);
        PyErr_SetString(PyExc_ValueError, "_edge: speed_columns must have one entry per row of B, pairs an even length");
        return -1;
    }
    self->input_matrix = PyMem_Malloc(self->n_speeds * self->n_torques * sizeof(double) + 1);
    self->on_wheels = PyMem_Malloc(self->n_frames + 1);
    if (self->input_matrix == NULL || self->on_wheels == NULL) {
        Py_DECREF(B);
        Py_DECREF(wheels);
        PyErr_NoMemory();
        return -1;
    }
    memcpy(self->input_matrix, PyArray_DATA(B), self->n_speeds * self->n_torques * sizeof(double));
    memcpy(self->on_wheels, PyArray_DATA(wheels), self->n_frames);
    Py_DECREF(B);
    Py_DECREF(wheels);
    Py_INCREF(local); self->local = local;
    Py_INCREF(factory); self->factory = factory;
    Py_INCREF(model); self->model = model;
    Py_INCREF(convention); self->convention = convention;
    for (int k = 0; k < FN_COUNT; ++k) {
        self->functions[k] = PyTuple_GET_ITEM(functions, k);
        Py_INCREF(self->functions[k]);
    }
    self->gravity_y = gravity_y;
    self->tolerance = tolerance;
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
    Py_CLEAR(self->local);
    Py_CLEAR(self->factory);
    Py_CLEAR(self->model);
    Py_CLEAR(self->convention);
    for (int k = 0; k < FN_COUNT; ++k)
        Py_CLEAR(self->functions[k]);
    return 0;
}

static void Edge_dealloc(Edge *self)
{
    PyObject_GC_UnTrack(self);
    Edge_clear(self);
    PyMem_Free(self->pairs);
    PyMem_Free(self->tree_q);
    PyMem_Free(self->speed_columns);
    PyMem_Free(self->input_matrix);
    PyMem_Free(self->on_wheels);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyMethodDef Edge_methods[] = {
    {"forward_dynamics", (PyCFunction)(void (*)(void))Edge_forward_dynamics, METH_FASTCALL,
     "forward_dynamics(q, u, tau) -> udot (n_speeds,) or None"},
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
