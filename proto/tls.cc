#include "proto/tls.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <openssl/bn.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/ssl.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include "proto/textproto.h"

namespace morphd::tls {
namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

[[noreturn]] void Fail(const std::string& what) {
  throw std::runtime_error("tls: " + what + ": " + LastError());
}

template <class T, void (*F)(T*)>
struct Deleter {
  void operator()(T* p) const { F(p); }
};
using Bio = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
using Key = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using Cert = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using Crl = std::unique_ptr<X509_CRL, Deleter<X509_CRL, X509_CRL_free>>;

// Reads `s` in place: `s` must outlive the BIO.
Bio MemBio(const std::string& s) {
  return Bio(BIO_new_mem_buf(s.data(), static_cast<int>(s.size())));
}

std::string BioText(BIO* b) {
  char* data = nullptr;
  const long n = BIO_get_mem_data(b, &data);
  return std::string(data, static_cast<size_t>(n));
}

Key NewKey() {
  Key k(EVP_EC_gen("P-256"));
  if (!k) Fail("EC key generation");
  return k;
}

std::string KeyPem(EVP_PKEY* k) {
  Bio b(BIO_new(BIO_s_mem()));
  if (!PEM_write_bio_PrivateKey(b.get(), k, nullptr, nullptr, 0, nullptr, nullptr)) Fail("key PEM");
  return BioText(b.get());
}

std::string CertPem(X509* c) {
  Bio b(BIO_new(BIO_s_mem()));
  if (!PEM_write_bio_X509(b.get(), c)) Fail("certificate PEM");
  return BioText(b.get());
}

Cert ParseCert(const std::string& pem, const std::string& what) {
  Bio b = MemBio(pem);
  Cert c(PEM_read_bio_X509(b.get(), nullptr, nullptr, nullptr));
  if (!c) throw ConfigError(what + ": no PEM certificate in it (" + LastError() + ")");
  return c;
}

Key ParseKey(const std::string& pem, const std::string& what) {
  Bio b = MemBio(pem);
  Key k(PEM_read_bio_PrivateKey(b.get(), nullptr, nullptr, nullptr));
  if (!k) throw ConfigError(what + ": no PEM private key in it (" + LastError() + ")");
  return k;
}

void AddExt(X509* cert, X509* issuer, int nid, const std::string& value) {
  X509V3_CTX ctx;
  X509V3_set_ctx_nodb(&ctx);
  X509V3_set_ctx(&ctx, issuer, cert, nullptr, nullptr, 0);
  X509_EXTENSION* ext = X509V3_EXT_conf_nid(nullptr, &ctx, nid, value.c_str());
  if (!ext) Fail("extension " + value);
  X509_add_ext(cert, ext, -1);
  X509_EXTENSION_free(ext);
}

// A certificate for `key` named `cn`, signed by (issuer, issuer_key), or self-signed.
Cert NewCert(EVP_PKEY* key, const std::string& cn, int days, X509* issuer, EVP_PKEY* issuer_key) {
  Cert c(X509_new());
  X509_set_version(c.get(), 2);
  BIGNUM* bn = BN_new();
  BN_rand(bn, 127, BN_RAND_TOP_ANY, BN_RAND_BOTTOM_ANY);
  BN_to_ASN1_INTEGER(bn, X509_get_serialNumber(c.get()));
  BN_free(bn);
  X509_gmtime_adj(X509_getm_notBefore(c.get()), -300);  // tolerate small clock skew
  X509_gmtime_adj(X509_getm_notAfter(c.get()), 86400L * days);
  X509_set_pubkey(c.get(), key);
  X509_NAME* name = X509_get_subject_name(c.get());
  X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_UTF8,
                             reinterpret_cast<const unsigned char*>(cn.c_str()), -1, -1, 0);
  X509_set_issuer_name(c.get(), issuer ? X509_get_subject_name(issuer) : name);
  (void)issuer_key;
  return c;
}

bool IsIp(const std::string& s) {
  in_addr a4;
  in6_addr a6;
  return inet_pton(AF_INET, s.c_str(), &a4) == 1 || inet_pton(AF_INET6, s.c_str(), &a6) == 1;
}

}  // namespace

std::string LastError() {
  std::string out;
  for (unsigned long e; (e = ERR_get_error()) != 0;) {
    char buf[256];
    ERR_error_string_n(e, buf, sizeof buf);
    const char* reason = ERR_reason_error_string(e);
    if (!out.empty()) out += "; ";
    out += reason ? reason : buf;
  }
  return out.empty() ? "no OpenSSL error" : out;
}

KeyPair MakeCa(const std::string& common_name, int days) {
  Key k = NewKey();
  Cert c = NewCert(k.get(), common_name, days, nullptr, nullptr);
  AddExt(c.get(), c.get(), NID_basic_constraints, "critical,CA:TRUE,pathlen:0");
  AddExt(c.get(), c.get(), NID_key_usage, "critical,keyCertSign,cRLSign");
  AddExt(c.get(), c.get(), NID_subject_key_identifier, "hash");
  if (!X509_sign(c.get(), k.get(), EVP_sha256())) Fail("signing the CA");
  return {KeyPem(k.get()), CertPem(c.get())};
}

KeyPair Issue(const KeyPair& ca, const IssueOptions& o) {
  if (o.common_name.empty()) throw ConfigError("a certificate needs a common name");
  Cert ca_cert = ParseCert(ca.cert_pem, "CA certificate");
  Key ca_key = ParseKey(ca.key_pem, "CA key");
  Key k = NewKey();
  Cert c = NewCert(k.get(), o.common_name, o.days, ca_cert.get(), ca_key.get());
  AddExt(c.get(), ca_cert.get(), NID_basic_constraints, "critical,CA:FALSE");
  AddExt(c.get(), ca_cert.get(), NID_key_usage, "critical,digitalSignature");
  AddExt(c.get(), ca_cert.get(), NID_ext_key_usage,
         o.role == Role::kServer ? "serverAuth" : "clientAuth");
  AddExt(c.get(), ca_cert.get(), NID_subject_key_identifier, "hash");
  AddExt(c.get(), ca_cert.get(), NID_authority_key_identifier, "keyid");
  if (!o.names.empty()) {
    std::string san;
    for (const auto& n : o.names) san += (san.empty() ? "" : ",") + std::string(IsIp(n) ? "IP:" : "DNS:") + n;
    AddExt(c.get(), ca_cert.get(), NID_subject_alt_name, san);
  }
  if (!X509_sign(c.get(), ca_key.get(), EVP_sha256())) Fail("signing " + o.common_name);
  return {KeyPem(k.get()), CertPem(c.get())};
}

std::string MakeCrl(const KeyPair& ca, const std::vector<std::string>& revoked, int days) {
  Cert ca_cert = ParseCert(ca.cert_pem, "CA certificate");
  Key ca_key = ParseKey(ca.key_pem, "CA key");
  Crl crl(X509_CRL_new());
  X509_CRL_set_version(crl.get(), 1);
  X509_CRL_set_issuer_name(crl.get(), X509_get_subject_name(ca_cert.get()));
  ASN1_TIME* t = ASN1_TIME_new();
  X509_gmtime_adj(t, -300);
  X509_CRL_set1_lastUpdate(crl.get(), t);
  X509_gmtime_adj(t, 86400L * days);
  X509_CRL_set1_nextUpdate(crl.get(), t);
  X509_gmtime_adj(t, 0);
  for (const auto& pem : revoked) {
    Cert c = ParseCert(pem, "revoked certificate");
    X509_REVOKED* r = X509_REVOKED_new();
    X509_REVOKED_set_serialNumber(r, X509_get_serialNumber(c.get()));
    X509_REVOKED_set_revocationDate(r, t);
    X509_CRL_add0_revoked(crl.get(), r);
  }
  ASN1_TIME_free(t);
  X509_CRL_sort(crl.get());
  if (!X509_CRL_sign(crl.get(), ca_key.get(), EVP_sha256())) Fail("signing the CRL");
  Bio b(BIO_new(BIO_s_mem()));
  if (!PEM_write_bio_X509_CRL(b.get(), crl.get())) Fail("CRL PEM");
  return BioText(b.get());
}

std::string CommonName(X509* cert) {
  if (!cert) return "";
  char buf[256] = {0};
  const int n = X509_NAME_get_text_by_NID(X509_get_subject_name(cert), NID_commonName, buf, sizeof buf);
  return n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string();
}

std::string CommonName(const std::string& cert_pem) {
  return CommonName(ParseCert(cert_pem, "certificate").get());
}

std::string SerialHex(const std::string& cert_pem) {
  Cert c = ParseCert(cert_pem, "certificate");
  BIGNUM* bn = ASN1_INTEGER_to_BN(X509_get_serialNumber(c.get()), nullptr);
  char* hex = BN_bn2hex(bn);
  std::string s(hex);
  OPENSSL_free(hex);
  BN_free(bn);
  return s;
}

std::string ReadFile(const std::string& path, const std::string& what) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw ConfigError(what + " '" + path + "': cannot read it");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

void WriteFile(const std::string& path, const std::string& contents, bool secret) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw ConfigError("cannot write '" + tmp + "'");
    ::chmod(tmp.c_str(), secret ? 0600 : 0644);
    f << contents;
    if (!f) throw ConfigError("cannot write '" + tmp + "'");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw ConfigError("cannot rename to '" + path + "'");
}

bool Configured(const proto::TlsConfig& c) {
  const int set = !c.ca_file().empty() + !c.cert_file().empty() + !c.key_file().empty();
  if (set == 0) {
    if (!c.crl_file().empty()) throw ConfigError("tls.crl_file is set but tls.ca_file, cert_file, key_file are not");
    return false;
  }
  if (set < 3) throw ConfigError("tls needs all of ca_file, cert_file and key_file (some are missing)");
  return true;
}

// --- Context ----------------------------------------------------------------------------------

std::shared_ptr<Context> Context::Server(const proto::TlsConfig& c) { return Make(c, true); }
std::shared_ptr<Context> Context::Client(const proto::TlsConfig& c) { return Make(c, false); }

std::shared_ptr<Context> Context::Make(const proto::TlsConfig& c, bool server) {
  if (!Configured(c)) throw ConfigError("tls: ca_file, cert_file and key_file are needed");
  ERR_clear_error();
  SSL_CTX* raw = SSL_CTX_new(server ? TLS_server_method() : TLS_client_method());
  if (!raw) Fail("SSL_CTX_new");
  std::shared_ptr<Context> ctx(new Context(raw));
  SSL_CTX_set_min_proto_version(raw, TLS1_3_VERSION);
  SSL_CTX_set_max_proto_version(raw, TLS1_3_VERSION);
  const std::string cert_what = "tls.cert_file '" + c.cert_file() + "'";
  const std::string key_what = "tls.key_file '" + c.key_file() + "'";
  Cert cert = ParseCert(ReadFile(c.cert_file(), "tls.cert_file"), cert_what);
  Key key = ParseKey(ReadFile(c.key_file(), "tls.key_file"), key_what);
  if (SSL_CTX_use_certificate(raw, cert.get()) != 1)
    throw ConfigError(cert_what + ": not usable (" + LastError() + ")");
  if (SSL_CTX_use_PrivateKey(raw, key.get()) != 1 || SSL_CTX_check_private_key(raw) != 1)
    throw ConfigError(key_what + ": does not match the certificate (" + LastError() + ")");
  // The fleet CA (every certificate in the file) is the only trust anchor.
  const std::string ca_pem = ReadFile(c.ca_file(), "tls.ca_file");
  X509_STORE* store = SSL_CTX_get_cert_store(raw);
  {
    Bio b = MemBio(ca_pem);
    int n = 0;
    while (X509* ca = PEM_read_bio_X509(b.get(), nullptr, nullptr, nullptr)) {
      X509_STORE_add_cert(store, ca);
      if (server) SSL_CTX_add_client_CA(raw, ca);
      X509_free(ca);
      ++n;
    }
    ERR_clear_error();  // the end of the file
    if (n == 0) throw ConfigError("tls.ca_file '" + c.ca_file() + "': no PEM certificate in it");
  }
  if (!c.crl_file().empty()) {
    const std::string crl_pem = ReadFile(c.crl_file(), "tls.crl_file");  // outlives the BIO
    Bio b = MemBio(crl_pem);
    ctx->crl_ = PEM_read_bio_X509_CRL(b.get(), nullptr, nullptr, nullptr);
    if (!ctx->crl_)
      throw ConfigError("tls.crl_file '" + c.crl_file() + "': no PEM CRL in it (" + LastError() + ")");
    X509_STORE_add_crl(store, ctx->crl_);
    X509_STORE_set_flags(store, X509_V_FLAG_CRL_CHECK);
  }
  // Robots present client certificates, servers server certificates; both are required.
  SSL_CTX_set_purpose(raw, server ? X509_PURPOSE_SSL_CLIENT : X509_PURPOSE_SSL_SERVER);
  SSL_CTX_set_verify(raw, SSL_VERIFY_PEER | SSL_VERIFY_FAIL_IF_NO_PEER_CERT, nullptr);
  SSL_CTX_set_verify_depth(raw, 2);
  SSL_CTX_set_num_tickets(raw, 0);  // no resumption: every session is a full handshake
  return ctx;
}

Context::~Context() {
  if (crl_) X509_CRL_free(crl_);
  SSL_CTX_free(ctx_);
}

bool Context::Revoked(X509* cert) const {
  if (!crl_ || !cert) return false;
  X509_REVOKED* r = nullptr;
  return X509_CRL_get0_by_cert(crl_, &r, cert) == 1;
}

// --- ClientChannel ----------------------------------------------------------------------------

ClientChannel::ClientChannel(std::shared_ptr<Context> ctx) : ctx_(std::move(ctx)) {
  // OpenSSL writes with write(2): a peer that closed must be an error return, not SIGPIPE.
  static std::once_flag once;
  std::call_once(once, [] {
    struct sigaction old {};
    if (sigaction(SIGPIPE, nullptr, &old) == 0 && old.sa_handler == SIG_DFL) signal(SIGPIPE, SIG_IGN);
  });
}

ClientChannel::~ClientChannel() {
  if (ssl_) SSL_free(ssl_);
}

bool ClientChannel::Wait(int e, double deadline_s) {
  pollfd p{fd_, static_cast<short>(e == SSL_ERROR_WANT_WRITE ? POLLOUT : POLLIN), 0};
  const double left = deadline_s - Now();
  const int ms = left <= 0 ? 0 : std::max(1, static_cast<int>(left * 1000));
  return ::poll(&p, 1, ms) == 1;
}

bool ClientChannel::Handshake(int fd, const std::string& host, double timeout_s, std::string* error) {
  fd_ = fd;
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
  ERR_clear_error();
  ssl_ = SSL_new(ctx_->native());
  if (!ssl_) {
    *error = LastError();
    return false;
  }
  SSL_set_fd(ssl_, fd);
  X509_VERIFY_PARAM* param = SSL_get0_param(ssl_);
  if (IsIp(host)) {
    X509_VERIFY_PARAM_set1_ip_asc(param, host.c_str());
  } else {
    X509_VERIFY_PARAM_set1_host(param, host.c_str(), 0);
    SSL_set_tlsext_host_name(ssl_, host.c_str());
  }
  const double deadline = Now() + timeout_s;
  while (true) {
    const int r = SSL_connect(ssl_);
    if (r == 1) return true;
    const int e = SSL_get_error(ssl_, r);
    if (e == SSL_ERROR_WANT_READ || e == SSL_ERROR_WANT_WRITE) {
      if (Wait(e, deadline)) continue;
      *error = "TLS handshake timed out";
      return false;
    }
    const long v = SSL_get_verify_result(ssl_);
    *error = v != X509_V_OK ? std::string("server certificate refused: ") +
                                  X509_verify_cert_error_string(v)
                            : "TLS handshake failed: " + LastError();
    return false;
  }
}

bool ClientChannel::Write(const std::string& bytes, double timeout_s) {
  const double deadline = Now() + timeout_s;
  size_t off = 0;
  ERR_clear_error();
  while (off < bytes.size()) {
    const int r = SSL_write(ssl_, bytes.data() + off, static_cast<int>(bytes.size() - off));
    if (r > 0) {
      off += static_cast<size_t>(r);
      continue;
    }
    const int e = SSL_get_error(ssl_, r);
    if ((e == SSL_ERROR_WANT_READ || e == SSL_ERROR_WANT_WRITE) && Wait(e, deadline)) continue;
    error_ = e == SSL_ERROR_WANT_READ || e == SSL_ERROR_WANT_WRITE ? "write timed out" : LastError();
    return false;
  }
  return true;
}

long ClientChannel::Read(char* buf, size_t n, double timeout_s) {
  const double deadline = Now() + timeout_s;
  ERR_clear_error();
  while (true) {
    const int r = SSL_read(ssl_, buf, static_cast<int>(n));
    if (r > 0) return r;
    const int e = SSL_get_error(ssl_, r);
    if (e == SSL_ERROR_WANT_READ || e == SSL_ERROR_WANT_WRITE) {
      if (Wait(e, deadline)) continue;
      return 0;
    }
    if (e == SSL_ERROR_ZERO_RETURN)
      error_.clear();  // close_notify: a clean close
    else if (e == SSL_ERROR_SYSCALL && ERR_peek_error() == 0)
      error_ = errno != 0 ? std::strerror(errno) : "";  // the socket closed or failed
    else
      error_ = LastError();
    return -1;
  }
}

void ClientChannel::Shutdown() {
  if (ssl_) SSL_shutdown(ssl_);
}

std::string ClientChannel::peer_common_name() const {
  if (!ssl_) return "";
  X509* c = SSL_get1_peer_certificate(ssl_);
  std::string cn = CommonName(c);
  if (c) X509_free(c);
  return cn;
}

}  // namespace morphd::tls
