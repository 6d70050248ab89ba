/* Shared declarations of the compiled kernels (the C files of gbnn_mission/native). */
#ifndef GBNN_H
#define GBNN_H

#include <stdint.h>

/* Bumped whenever a function's signature changes: the loader refuses a library built from other
 * sources (gbnn_mission/native/__init__.py ABI). */
#define GBNN_ABI 1

long long gbnn_abi(void);

#endif
