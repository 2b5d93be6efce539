// A throwaway fleet PKI for tests, made at test time (proto/tls.h): a CA, server and robot
// certificates and revocation lists, written to a fresh temporary directory that is removed
// afterwards. Nothing here is committed key material.
#pragma once

#include <stdlib.h>

#include <filesystem>
#include <string>
#include <vector>

#include "proto/config.pb.h"
#include "proto/tls.h"

namespace morphd::testing {

class TestPki {
 public:
  TestPki() : ca_(tls::MakeCa("morphd test CA", 2)) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "morphd-pki-XXXXXX").string();
    dir_ = ::mkdtemp(tmpl.data()) ? tmpl : std::string();
    Write("ca.pem", ca_.cert_pem);
  }
  ~TestPki() {
    std::error_code ec;
    if (!dir_.empty()) std::filesystem::remove_all(dir_, ec);
  }
  TestPki(const TestPki&) = delete;
  TestPki& operator=(const TestPki&) = delete;

  const std::string& dir() const { return dir_; }
  const tls::KeyPair& ca() const { return ca_; }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  std::string Write(const std::string& name, const std::string& contents) const {
    tls::WriteFile(Path(name), contents, false);
    return Path(name);
  }
  // Issues `cn` (server certificates name 127.0.0.1) and returns this end's TlsConfig.
  proto::TlsConfig Issue(const std::string& cn, tls::Role role) {
    auto k = tls::Issue(ca_, {cn, role, role == tls::Role::kServer
                                            ? std::vector<std::string>{"127.0.0.1", "localhost"}
                                            : std::vector<std::string>{}, 2});
    certs_.push_back(k.cert_pem);
    proto::TlsConfig c;
    c.set_ca_file(Path("ca.pem"));
    c.set_cert_file(Write(cn + ".pem", k.cert_pem));
    c.set_key_file(Write(cn + ".key", k.key_pem));
    return c;
  }
  // Writes crl.pem revoking the given certificates (PEM) and returns its path.
  std::string Revoke(const std::vector<std::string>& cert_pems) {
    return Write("crl.pem", tls::MakeCrl(ca_, cert_pems));
  }

 private:
  tls::KeyPair ca_;
  std::string dir_;
  std::vector<std::string> certs_;
};

}  // namespace morphd::testing
