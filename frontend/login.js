"use strict";
document.getElementById("login-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = new FormData(event.target);
  const response = await fetch("/api/auth/login", {
    method: "POST", headers: { "Content-Type": "application/json" }, credentials: "same-origin",
    body: JSON.stringify({ email: form.get("email"), password: form.get("password") }),
  });
  if (response.ok) { location.href = "/dashboard"; return; }
  const data = await response.json().catch(() => ({}));
  document.getElementById("status").textContent = data.detail || "Login failed";
});
