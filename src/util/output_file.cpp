#include "util/output_file.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "scene/scene.h"
#include "util/input_file.h"

namespace canopy {
namespace fs = std::filesystem;

namespace {

fs::path folder_of(const std::string& path) {
    fs::path parent = fs::path(path).parent_path();
    return parent.empty() ? fs::path(".") : parent;
}

// An existing `path` must be a regular file (which the rename replaces): a
// directory, a named pipe, a socket or a device in its place is an error.
void check_target(const std::string& path, const std::string& noun) {
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (st.type() == fs::file_type::directory) throw InputError(path + ": is a directory, not a " + noun);
    if (fs::exists(st) && st.type() != fs::file_type::regular)
        throw InputError(path + ": is " + file_type_name(st.type()) + ", not a regular file");
}

// The first of `folder`'s ancestors that exists, when it is not a directory
// (a regular file or a named pipe where a folder should be): `doing` fails
// naming it. Nothing when the first that exists is a directory.
void check_ancestors(const fs::path& folder, const std::string& path, const std::string& doing) {
    std::error_code ec;
    for (fs::path up = folder.parent_path(); !up.empty(); up = up.parent_path()) {
        const fs::file_status st = fs::status(up, ec);
        if (st.type() == fs::file_type::directory) return;
        if (fs::exists(st))
            throw InputError(path + ": cannot " + doing + " (" + up.string() + " is " + file_type_name(st.type()) +
                             ", not a directory)");
        if (up == up.root_path()) return;
    }
}

}  // namespace

void check_output_path(const std::string& path, const char* what) {
    if (path.empty()) throw InputError(std::string("empty ") + what + " path");
    check_target(path, std::string(what) + " file");
    const fs::path folder = folder_of(path);
    const std::string doing = std::string("write the ") + what;
    std::error_code ec;
    const fs::file_status st = fs::status(folder, ec);
    if (fs::exists(st) && st.type() != fs::file_type::directory)
        throw InputError(path + ": cannot " + doing + " (" + folder.string() + " is " + file_type_name(st.type()) +
                         ", not a directory)");
    if (st.type() == fs::file_type::not_found) {
        check_ancestors(folder, path, doing);
        throw InputError(path + ": cannot " + doing + " (folder " + folder.string() + " does not exist)");
    }
    if (::access(folder.c_str(), W_OK | X_OK) != 0)
        throw InputError(path + ": cannot " + doing + " (folder " + folder.string() + ": " + std::strerror(errno) + ")");
}

void make_output_folder(const std::string& dir, const char* what) {
    if (dir.empty()) throw InputError(std::string("empty ") + what + " folder path");
    std::error_code ec;
    const fs::file_status st = fs::status(dir, ec);
    if (fs::exists(st) && st.type() != fs::file_type::directory)
        throw InputError(dir + ": is " + file_type_name(st.type()) + ", not a directory");
    if (st.type() == fs::file_type::not_found) check_ancestors(dir, dir, "create the directory");
    fs::create_directories(dir, ec);
    if (ec) throw InputError(dir + ": cannot create the directory (" + ec.message() + ")");
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
    check_target(path, "file");
    // mkstemp: a fresh name in the target's folder, so the rename cannot cross
    // file systems and two writers never share a temporary.
    std::string tmp = (folder_of(path) / (fs::path(path).filename().string() + ".tmp-XXXXXX")).string();
    int fd = ::mkstemp(tmp.data());
    if (fd < 0) throw InputError(path + ": cannot write (" + std::strerror(errno) + ")");
    // Any failure removes the temporary (closing it first while it is open).
    auto fail = [&](const char* step) {
        const std::string reason = std::strerror(errno);
        if (fd >= 0) ::close(fd);
        ::unlink(tmp.c_str());
        throw InputError(path + ": cannot write (" + step + ": " + reason + ")");
    };
    const char* p = bytes.data();
    size_t left = bytes.size();
    while (left > 0) {
        const ssize_t n = ::write(fd, p, left);
        if (n < 0) {
            if (errno == EINTR) continue;
            fail("write");
        }
        p += n;
        left -= size_t(n);
    }
    // mkstemp makes the file 0600; give it the usual mode for new files.
    const mode_t mask = ::umask(0);
    ::umask(mask);
    if (::fchmod(fd, 0666 & ~mask) != 0) fail("chmod");
    const int closed = ::close(fd);
    fd = -1;
    if (closed != 0) fail("close");
    if (std::rename(tmp.c_str(), path.c_str()) != 0) fail("rename");
}

}  // namespace canopy
