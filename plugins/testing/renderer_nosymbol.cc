// Test plugin: a shared library named like a renderer plugin that does not
// export the nerfvins_plugin_v1 entry point. The host must refuse it with
// UNIMPLEMENTED.
#include "nerfvins/plugin_abi.h"

extern "C" NV_PLUGIN_EXPORT int nerfvins_not_a_plugin_entry(void) { return 42; }
