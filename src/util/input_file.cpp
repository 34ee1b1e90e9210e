#include "util/input_file.h"

#include <cerrno>
#include <cstring>

#include <unistd.h>

#include "scene/scene.h"

namespace canopy {
namespace fs = std::filesystem;

namespace {

std::string reason(int error) { return error == EACCES ? "permission denied" : std::strerror(error); }

}  // namespace

std::string file_type_name(fs::file_type type) {
    switch (type) {
        case fs::file_type::regular: return "a regular file";
        case fs::file_type::directory: return "a directory";
        case fs::file_type::fifo: return "a named pipe (FIFO)";
        case fs::file_type::socket: return "a socket";
        case fs::file_type::character: return "a character device";
        case fs::file_type::block: return "a block device";
        case fs::file_type::symlink: return "a symbolic link";
        default: return "a file of unknown type";
    }
}

void check_input_path(const std::string& path, const char* what) {
    if (path.empty()) throw InputError(std::string("empty ") + what + " file path");
    // status() follows symbolic links: what counts is the file they lead to.
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (st.type() == fs::file_type::not_found) throw InputError(path + ": no such file");
    if (ec) throw InputError(path + ": cannot be read (" + reason(ec.value()) + ")");
    if (st.type() == fs::file_type::directory)
        throw InputError(path + ": is a directory, not a " + what + " file");
    if (st.type() != fs::file_type::regular)
        throw InputError(path + ": is " + file_type_name(st.type()) + ", not a regular file");
    if (::access(path.c_str(), R_OK) != 0) throw InputError(path + ": cannot be read (" + reason(errno) + ")");
}

}  // namespace canopy
