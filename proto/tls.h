// TLS 1.3 for the control plane, over Debian's OpenSSL: the fleet's certificates (a CA, one
// certificate per server and per robot, a revocation list), the contexts both ends use, and a
// blocking-with-timeouts client channel over a connected socket (clients/session.cc, tests).
// The server side runs the same SSL_CTX under asio::ssl (server/control.cc).
//
//   auto ca = tls::MakeCa("morphd fleet CA", 3650);
//   auto srv = tls::Issue(ca, {.common_name = "server-1", .role = tls::Role::kServer,
//                              .names = {"127.0.0.1", "policy.lan"}});
//   auto go1 = tls::Issue(ca, {.common_name = "go1-07", .role = tls::Role::kRobot});
//   std::string crl = tls::MakeCrl(ca, {go1.cert_pem});   // revokes go1-07
//
// Roles are enforced: a server certificate carries serverAuth, a robot's clientAuth, and each
// end checks the other's purpose, so a robot's certificate cannot pose as a server. Errors in
// configuration (missing or unreadable files, a key that does not match) throw ConfigError
// naming the file. Thread-safety: free functions are safe from any thread; a Context may be
// shared; a ClientChannel is used by one thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "proto/config.pb.h"

typedef struct ssl_ctx_st SSL_CTX;
typedef struct ssl_st SSL;
typedef struct x509_st X509;
typedef struct X509_crl_st X509_CRL;

namespace morphd::tls {

struct KeyPair {
  std::string key_pem;   // PKCS#8 private key (EC P-256)
  std::string cert_pem;  // X.509 certificate
};

enum class Role { kServer, kRobot };

struct IssueOptions {
  std::string common_name;
  Role role = Role::kRobot;
  // subjectAltName entries of a server certificate: IP addresses or DNS names the robots use.
  std::vector<std::string> names;
  int days = 365;
};

// A self-signed fleet CA. Throws std::runtime_error if OpenSSL fails.
KeyPair MakeCa(const std::string& common_name, int days);
// A certificate for `o`, signed by `ca` (random 128-bit serial).
KeyPair Issue(const KeyPair& ca, const IssueOptions& o);
// A CRL signed by `ca` that revokes each certificate in `revoked` (PEM), valid `days`.
std::string MakeCrl(const KeyPair& ca, const std::vector<std::string>& revoked, int days = 30);

// The common name of a certificate (PEM or X509), "" if none.
std::string CommonName(const std::string& cert_pem);
std::string CommonName(X509* cert);
// Serial number in hex.
std::string SerialHex(const std::string& cert_pem);

// Reads a whole file; throws ConfigError("<what> '<path>': cannot read ...").
std::string ReadFile(const std::string& path, const std::string& what);
// Writes `contents` to `path` with mode 0600 (keys) or 0644.
void WriteFile(const std::string& path, const std::string& contents, bool secret);

// True when `c` names all three of ca_file, cert_file, key_file; throws ConfigError when only
// some are set.
bool Configured(const proto::TlsConfig& c);

// An SSL_CTX for TLS 1.3 only, with this end's certificate and key, peers verified against the
// CA (and the CRL when set), the peer's certificate required and its purpose checked.
// Reads the files now; throws ConfigError naming the file that is wrong.
class Context {
 public:
  static std::shared_ptr<Context> Server(const proto::TlsConfig& c);
  static std::shared_ptr<Context> Client(const proto::TlsConfig& c);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;
  SSL_CTX* native() const { return ctx_; }
  // True when `cert` is on this context's revocation list.
  bool Revoked(X509* cert) const;

 private:
  static std::shared_ptr<Context> Make(const proto::TlsConfig& c, bool server);
  explicit Context(SSL_CTX* ctx) : ctx_(ctx) {}
  SSL_CTX* ctx_;
  X509_CRL* crl_ = nullptr;
};

// One TLS connection on an already connected socket (blocking or not; waits with poll).
class ClientChannel {
 public:
  explicit ClientChannel(std::shared_ptr<Context> ctx);
  ~ClientChannel();
  ClientChannel(const ClientChannel&) = delete;
  ClientChannel& operator=(const ClientChannel&) = delete;

  // Handshake on `fd` (not owned), checking the server's certificate names `host` (an IP
  // address or DNS name). False with `*error` saying why (e.g. "certificate verify failed:
  // certificate revoked").
  bool Handshake(int fd, const std::string& host, double timeout_s, std::string* error);
  // Sends all of `bytes` within the timeout.
  bool Write(const std::string& bytes, double timeout_s);
  // Bytes read (> 0), 0 when nothing came within the timeout (0 s: only what is buffered), -1
  // when the peer closed or the connection failed.
  long Read(char* buf, size_t n, double timeout_s);
  // Sends close_notify (best effort).
  void Shutdown();
  std::string peer_common_name() const;
  // Why the last Read or Write failed ("" when the peer simply closed).
  const std::string& error() const { return error_; }

 private:
  bool Wait(int ssl_error, double deadline_s);
  std::shared_ptr<Context> ctx_;
  SSL* ssl_ = nullptr;
  int fd_ = -1;
  std::string error_;
};

// Human-readable text of OpenSSL's error queue (clears it), e.g. "certificate verify failed".
std::string LastError();

}  // namespace morphd::tls
