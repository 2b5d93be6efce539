// Discovery of the policy servers of a fleet (deploy/README.md, "Policy servers on Kubernetes"):
// each configured server name resolves to every IPv4 address it has (a Kubernetes headless
// Service answers with every ready replica), and each robot orders those addresses by
// rendezvous hashing of its own id, so that robots spread over the replicas, every robot
// prefers the same one each time, and a replica's loss moves only the robots it served.
//
// Pure functions (the resolver call aside); thread-safe. Errors are std::runtime_error naming
// the name or file that was wrong.
#pragma once

#include <netinet/in.h>

#include <cstdint>
#include <string>
#include <vector>

namespace morphd::clients {

// Every IPv4 address of `host` (a dotted quad, a name in `hosts_file`, or a name the system
// resolver knows: getaddrinfo, /etc/hosts then DNS), each with `port`, duplicates removed, in
// the order found. `hosts_file` ("" = none) is a file in /etc/hosts format ("address name
// [alias ...]", '#' comments), read on every call and consulted before the system resolver:
// it lets drills and tests on one machine give one name several loopback addresses. Throws
// std::runtime_error when the file cannot be read or the name has no IPv4 address.
std::vector<sockaddr_in> ResolveAllIpv4(const std::string& host, uint16_t port,
                                        const std::string& hosts_file = "");

// The addresses of `name` in the hosts-format `text` (IPv4 only; IPv6 lines are skipped).
std::vector<in_addr> HostsLookup(const std::string& text, const std::string& name);

// Rendezvous (highest random weight) score of `address` for the robot `robot_id`.
uint64_t RendezvousScore(const std::string& robot_id, const sockaddr_in& address);
// `addresses` sorted by descending score for `robot_id` (ties: as given).
void RendezvousOrder(const std::string& robot_id, std::vector<sockaddr_in>* addresses);

}  // namespace morphd::clients
