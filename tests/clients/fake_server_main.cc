// morphd-fake-server: the tests' fake policy server (tests/clients/fake_server.h) as a
// process, for demos of the robot daemon's watchdog without a trained policy: it answers every
// observation with the same action (default 0: the default standing posture).
//   morphd-fake-server [--tcp_port 7800] [--udp_port 7801] [--action 0.0] [--duration S]
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "tests/clients/fake_server.h"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }
}  // namespace

int main(int argc, char** argv) {
  int tcp = 7800, udp = 7801;
  double action = 0, duration = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--tcp_port") tcp = std::atoi(argv[i + 1]);
    else if (a == "--udp_port") udp = std::atoi(argv[i + 1]);
    else if (a == "--action") action = std::atof(argv[i + 1]);
    else if (a == "--duration") duration = std::atof(argv[i + 1]);
    else {
      std::fprintf(stderr, "morphd-fake-server: unknown flag %s\n", a.c_str());
      return 2;
    }
  }
  morphd::testing::FakeServer server;
  server.set_ports(static_cast<uint16_t>(tcp), static_cast<uint16_t>(udp));
  server.set_action_value(static_cast<float>(action));
  server.Start();
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::printf("morphd-fake-server: tcp %d udp %d, answering every observation with %g rad\n", tcp,
              udp, action);
  std::fflush(stdout);
  const double t0 = morphd::clients::MonotonicSeconds();
  while (!g_stop && (duration <= 0 || morphd::clients::MonotonicSeconds() - t0 < duration))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::printf("morphd-fake-server: %d sessions, %llu observations answered\n", server.sessions(),
              static_cast<unsigned long long>(server.answered()));
  server.Stop();
  return 0;
}
