// Entry point: build the app on the page and connect to the service.
import { App } from './app.js';

const app = new App(document.body);
window.rtm = app; // for the end-to-end tests and the console
app.start();
