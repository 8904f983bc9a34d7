// The API docs page (/docs): Swagger UI, vendored (web/vendor/swagger-ui), on our own
// OpenAPI document; an external script so the page needs no inline code.
window.ui = SwaggerUIBundle({
  url: "/openapi.json",
  dom_id: "#swagger-ui",
  deepLinking: true,
  presets: [SwaggerUIBundle.presets.apis],
  layout: "BaseLayout",
  validatorUrl: null,
});
