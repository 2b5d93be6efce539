#include "clients/discovery.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <sys/socket.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "clients/udp_socket.h"
#include "proto/wire.h"

namespace morphd::clients {
namespace {

bool SameAddress(const sockaddr_in& a, const sockaddr_in& b) {
  return a.sin_addr.s_addr == b.sin_addr.s_addr && a.sin_port == b.sin_port;
}

void AddUnique(std::vector<sockaddr_in>* out, in_addr ip, uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr = ip;
  for (const auto& b : *out)
    if (SameAddress(a, b)) return;
  out->push_back(a);
}

}  // namespace

std::vector<in_addr> HostsLookup(const std::string& text, const std::string& name) {
  std::vector<in_addr> out;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream words(line);
    std::string address, n;
    if (!(words >> address)) continue;
    in_addr ip{};
    if (::inet_pton(AF_INET, address.c_str(), &ip) != 1) continue;  // IPv6 or junk
    while (words >> n)
      if (n == name) {
        out.push_back(ip);
        break;
      }
  }
  return out;
}

std::vector<sockaddr_in> ResolveAllIpv4(const std::string& host, uint16_t port,
                                        const std::string& hosts_file) {
  std::vector<sockaddr_in> out;
  in_addr ip{};
  if (::inet_pton(AF_INET, host.c_str(), &ip) == 1) {
    AddUnique(&out, ip, port);
    return out;
  }
  if (!hosts_file.empty()) {
    std::ifstream f(hosts_file);
    if (!f) throw std::runtime_error("session.hosts_file " + hosts_file + " cannot be read");
    std::stringstream text;
    text << f.rdbuf();
    for (const auto& a : HostsLookup(text.str(), host)) AddUnique(&out, a, port);
    if (!out.empty()) return out;
  }
  addrinfo hints{}, *res = nullptr;
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  const int rc = ::getaddrinfo(host.c_str(), nullptr, &hints, &res);
  if (rc != 0 || res == nullptr)
    throw std::runtime_error("cannot resolve host '" + host + "': " +
                             (rc != 0 ? gai_strerror(rc) : "no address") +
                             (hosts_file.empty() ? "" : " (and not in " + hosts_file + ")"));
  for (const addrinfo* r = res; r; r = r->ai_next)
    if (r->ai_family == AF_INET)
      AddUnique(&out, reinterpret_cast<const sockaddr_in*>(r->ai_addr)->sin_addr, port);
  ::freeaddrinfo(res);
  if (out.empty()) throw std::runtime_error("cannot resolve host '" + host + "': no IPv4 address");
  return out;
}

uint64_t RendezvousScore(const std::string& robot_id, const sockaddr_in& address) {
  // FNV-1a over "robot_id|ip:port", then SplitMix64 to spread the bits.
  uint64_t h = 1469598103934665603ull;
  auto mix = [&h](const std::string& s) {
    for (unsigned char c : s) {
      h ^= c;
      h *= 1099511628211ull;
    }
  };
  mix(robot_id);
  mix("|");
  mix(FormatAddress(address));
  return wire::SplitMix64(h);
}

void RendezvousOrder(const std::string& robot_id, std::vector<sockaddr_in>* addresses) {
  std::stable_sort(addresses->begin(), addresses->end(),
                   [&robot_id](const sockaddr_in& a, const sockaddr_in& b) {
                     return RendezvousScore(robot_id, a) > RendezvousScore(robot_id, b);
                   });
}

}  // namespace morphd::clients
