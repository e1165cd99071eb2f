#pragma once
/// @file
/// Value-or-error results for per-frame operations, and the configuration error type.
///
/// Per-frame failures (a cone that cannot be localised, a corrupt image) are returned as a
/// `Result<T>` carrying a human-readable message; configuration errors (a bad rig file) are
/// thrown once at load time as `ConfigError`.

#include <stdexcept>
#include <string>
#include <utility>
#include <variant>

namespace conesight::core {

/// Why an operation failed, for a person to read.
struct Error {
  std::string message;  ///< for logs and reports; not meant to be parsed
};

/// Either a value or an `Error`. A small stand-in for C++23 `std::expected`.
template <typename T>
class [[nodiscard]] Result {
 public:
  /// Implicit, so a function returning Result<T> can `return value;`.
  Result(T value) : data_(std::move(value)) {}  // NOLINT: implicit on purpose
  /// Implicit, so a function can `return fail("why");`.
  Result(Error error) : data_(std::move(error)) {}  // NOLINT: implicit on purpose

  /// True when a value is held.
  bool ok() const { return std::holds_alternative<T>(data_); }
  /// Same as ok(), for `if (auto r = f())`.
  explicit operator bool() const { return ok(); }

  /// The value. Precondition: ok(); otherwise throws std::logic_error with the message.
  const T& value() const& {
    check();
    return std::get<T>(data_);
  }
  /// Mutable access; same precondition.
  T& value() & {
    check();
    return std::get<T>(data_);
  }
  /// Moves the value out of a temporary result; same precondition.
  T&& value() && {
    check();
    return std::get<T>(std::move(data_));
  }
  const T& operator*() const& { return value(); }   ///< value(); throws when !ok()
  const T* operator->() const { return &value(); }  ///< &value(); throws when !ok()

  /// The error. Precondition: !ok().
  const Error& error() const { return std::get<Error>(data_); }

 private:
  void check() const {
    if (!ok()) throw std::logic_error("Result has no value: " + error().message);
  }
  std::variant<T, Error> data_;
};

/// A failed result with a message.
inline Error fail(std::string message) { return Error{std::move(message)}; }

/// Thrown at load time for a bad configuration: names the file, the key and the reason.
class ConfigError : public std::runtime_error {
 public:
  /// `file` is a path or a source name; `key` may be dotted ("mono.enabled") or empty when the
  /// whole source is at fault. what() is "file: 'key': reason", the key part only if non-empty.
  ConfigError(const std::string& file, const std::string& key, const std::string& reason)
      : std::runtime_error(file + ": " + (key.empty() ? "" : "'" + key + "': ") + reason),
        file_(file),
        key_(key),
        reason_(reason) {}
  const std::string& file() const { return file_; }      ///< path or source name, as given
  const std::string& key() const { return key_; }        ///< offending key; empty: whole source
  const std::string& reason() const { return reason_; }  ///< the reason alone, no file or key

 private:
  std::string file_, key_, reason_;
};

}  // namespace conesight::core
