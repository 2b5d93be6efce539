// wake-up lateness of a sleeping thread: modes: slack (default 50us vs 1ns), spinner on other cpu / same cpu
#include <pthread.h>
#include <sched.h>
#include <sys/prctl.h>
#include <time.h>
#include <unistd.h>
#include <sys/resource.h>
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>
static int64_t now() { timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1000000000LL + t.tv_nsec; }
static void pin(int c) { cpu_set_t s; CPU_ZERO(&s); CPU_SET(c, &s); pthread_setaffinity_np(pthread_self(), sizeof s, &s); }
int main(int argc, char** argv) {
  double secs = atof(argv[1]); int slack1 = atoi(argv[2]); int spin = atoi(argv[3]);  // spin: 0 none, 1 other cpu, 2 same cpu nice19
  int period_us = argc > 4 ? atoi(argv[4]) : 2000;
  std::atomic<bool> stop{false};
  std::thread sp;
  if (spin) sp = std::thread([&] { pin(spin == 1 ? 0 : 1); if (spin == 2) setpriority(PRIO_PROCESS, 0, 19);
    if (spin == 3) { sched_param p{}; if (pthread_setschedparam(pthread_self(), SCHED_IDLE, &p)) { perror("idle"); } }
    while (!stop.load(std::memory_order_relaxed)) { __builtin_ia32_pause(); } });
  pin(1);
  if (slack1) prctl(PR_SET_TIMERSLACK, 1);
  std::vector<double> late;
  int64_t next = now(), end = next + (int64_t)(secs * 1e9);
  while (now() < end) {
    next += period_us * 1000LL;
    timespec ts{(time_t)(next / 1000000000), (long)(next % 1000000000)};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    late.push_back((now() - next) / 1000.0);
  }
  stop = true; if (sp.joinable()) sp.join();
  std::sort(late.begin(), late.end());
  auto q = [&](double p) { return late[std::min(late.size() - 1, (size_t)(p * late.size()))]; };
  printf("slack1=%d spin=%d period=%dus n=%zu p50 %.0f p90 %.0f p99 %.0f p999 %.0f max %.0f us\n", slack1, spin, period_us, late.size(), q(.5), q(.9), q(.99), q(.999), late.back());
}
