// CPU time of the calling thread in milliseconds (CLOCK_THREAD_CPUTIME_ID):
// stage timings that stay meaningful on a machine shared with other work.
#pragma once

#include <time.h>

namespace nerfvins::nerf {

inline double ThreadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

}  // namespace nerfvins::nerf
