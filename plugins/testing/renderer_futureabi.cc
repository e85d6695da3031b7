// Test plugin: a library that only exports a future entry point
// (nerfvins_plugin_v2). The host must refuse it with FAILED_PRECONDITION
// naming ABI 2 and its own ABI.
#include "nerfvins/plugin_abi.h"

extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v2(void* out) { return out == nullptr ? 1 : 0; }
