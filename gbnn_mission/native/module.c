/* The extension module's entry point: gbnn_mission.native._gbnn is a shared library of plain C
 * functions that gbnn_mission/native/__init__.py loads with ctypes; importing it as a module
 * works too (it has no Python functions) and is what setuptools builds. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "gbnn.h"

static struct PyModuleDef gbnn_module = {PyModuleDef_HEAD_INIT, "_gbnn",
                                         "compiled GBNN kernels (loaded with ctypes)", -1, NULL};

PyMODINIT_FUNC PyInit__gbnn(void) {
    PyObject *m = PyModule_Create(&gbnn_module);
    if (m != NULL && PyModule_AddIntConstant(m, "ABI", GBNN_ABI) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}

long long gbnn_abi(void) { return GBNN_ABI; }

#ifndef GBNN_SOURCES
#define GBNN_SOURCES "unknown"
#endif
/* The digest of the sources this library was built from (setup.py, native/digest.py). */
const char *gbnn_sources(void) { return GBNN_SOURCES; }
