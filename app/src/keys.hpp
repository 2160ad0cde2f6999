// `heli keys init DIR`: the files of DDS Security (dds.security.dir) for every heli node.
#pragma once

#include <string>

namespace heli {

// Makes, with the openssl command, in the new or empty folder `dir`: a CA (ca.pem, ca.key) that
// is both the identity and the permissions CA; the signed governance (governance.p7s); and per
// identity a certificate, its key and its signed permissions. Valid for `days` days. Returns
// the exit code: 0, 2 (dir not empty, or openssl failed: its messages are in dir/openssl.log).
int init_keys(const std::string& dir, int days);

}  // namespace heli
