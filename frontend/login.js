// The researchers' login: on success to the dashboard, else the server's reason.

import { post } from "/static/api.js";
import { DASHBOARD_URL, startPage } from "/static/shell.js";

document.getElementById("login-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = new FormData(event.target);
  try {
    await post("/api/auth/login", { email: form.get("email"), password: form.get("password") },
      { loginUrl: false });
    location.assign(DASHBOARD_URL);
  } catch (error) {
    document.getElementById("status").textContent = error.message || "Login failed";
  }
});
startPage();
